#!/usr/bin/env bash
# The peer benchmark (issue 20): our program, Mitsuba 3 and Radiance at the same Cornell box
# floor points, one table. Not part of CI or `cargo test`. See bench/peers/README.md.
#
#   bench/peers/run.sh            # the full run (25 minutes on 2 loaded cores)
#   bench/peers/run.sh --quick    # a few settings, well under a minute after the installs
#
# Makes bench/peers/.venv (gitignored) with Mitsuba 3 and pyradiance from the Python
# registry, builds our binary (cargo build --release), and runs bench.py; its output folder
# is bench/peers/out (gitignored). Run it under `nice -n 19` on a shared machine.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/../.." && pwd)"
venv="$here/.venv"

if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet --upgrade pip
fi
"$venv/bin/pip" install --quiet -r "$here/requirements.txt"

# Mitsuba's llvm_ad_rgb variant needs a shared libLLVM that Dr.Jit can load (LLVM 15 fails
# to compile its kernels; 19 works). Use the newest one found; without one, scalar_rgb.
if [ -z "${DRJIT_LIBLLVM_PATH:-}" ]; then
    llvm="$(ls /usr/lib/x86_64-linux-gnu/libLLVM.so.1[6-9]* /usr/lib/x86_64-linux-gnu/libLLVM.so.2* \
            /usr/lib/x86_64-linux-gnu/libLLVM-1[6-9].so* 2>/dev/null | sort -V | tail -n 1 || true)"
    if [ -z "$llvm" ] && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
        echo "installing libllvm19 for Mitsuba's LLVM variant (apt-get)"
        apt-get install -y -q libllvm19 >/dev/null
        llvm="$(ls /usr/lib/x86_64-linux-gnu/libLLVM.so.19* | tail -n 1)"
    fi
    if [ -n "$llvm" ]; then
        export DRJIT_LIBLLVM_PATH="$llvm"
    else
        echo "no libLLVM >= 16: Mitsuba runs its scalar_rgb variant"
        export PEERS_MITSUBA_VARIANT="${PEERS_MITSUBA_VARIANT:-scalar_rgb}"
    fi
fi

(cd "$root" && cargo build --release --quiet)
cd "$here"
exec "$venv/bin/python" bench.py --binary "$root/target/release/radiosity" "$@"
