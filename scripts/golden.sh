#!/usr/bin/env bash
# scripts/golden.sh BIN OUTDIR [ROOT]: runs a fixed set of about 30 CLI jobs (every solver,
# method, storage, export and render mode, viewfactors, study --quick, the bad-input fixtures)
# with the binary BIN, writing their outputs under OUTDIR; data paths are relative to ROOT (the
# repository). For restructurings that must keep outputs unchanged:
#   git worktree add ../old OLD_COMMIT && (cd ../old && cargo build --release)
#   scripts/golden.sh ../old/target/release/radiosity /tmp/old
#   cargo build --release && scripts/golden.sh target/release/radiosity /tmp/new
#   scripts/golden-compare.sh /tmp/old /tmp/new     # prints "golden: identical"

set -u
BIN=$(realpath "$1"); OUT=$(realpath -m "$2"); ROOT=$(git -C "$(dirname "$0")" rev-parse --show-toplevel)
rm -rf "$OUT"; mkdir -p "$OUT"
cd "${3:-$ROOT}"
run() { name=$1; shift; mkdir -p "$OUT/$name"; "$BIN" "$@" --out "$OUT/$name" --quiet >"$OUT/$name/stdout" 2>"$OUT/$name/stderr"; echo $? >"$OUT/$name/rc"; }
run default --export ply,gltf,glb
run obj solve data/cornell_box.obj --max-edge 40 --export ply,gltf,glb
for s in lu jacobi gauss-seidel shooting krylov; do run cube-$s solve data/scenes/closed_cube.json --solver $s; done
run cube-shoot-tr solve data/scenes/closed_cube.json --solver shooting --true-residual --overshoot
run cube-hemi solve data/scenes/closed_cube.json --formfactor hemicube --hemicube-res 64
run cornell-hemi solve --formfactor hemicube --hemicube-res 64 --max-edge 80
run cornell-analytic solve --formfactor analytic --max-edge 120
run cornell-sparse solve --sparse-threshold 1e-4 --max-edge 60
run cornell-shoot solve --solver shooting --max-edge 80 --rays 256
run cornell-purerays solve --pure-rays --max-edge 80 --rays 256 --solver lu
run spheres solve data/scenes/cornell_spheres.json --max-edge 80
run render-gather render --max-edge 80 --width 48 --height 48 --gather-rays 16
run render-gouraud render --max-edge 80 --width 48 --height 48 --mode gouraud --false-color
run render-spheres render data/scenes/cornell_spheres.json --max-edge 80 --width 48 --height 48 --gather-rays 8
run render-phong-grid render data/cornell_box.obj --max-edge 80 --width 40 --height 40 --mode phong --accel grid --gather-rays 8
run render-sphere render --max-edge 80 --width 40 --height 40 --gather-rays 4 --sphere 250,100,250,60,0.8,0.1 --sphereflake 400,0,150,40,2,0.9
mkdir -p "$OUT/vf"; "$BIN" viewfactors data/scenes/closed_cube.json --json "$OUT/vf/vf.json" --csv "$OUT/vf/vf.csv" --quiet >"$OUT/vf/stdout" 2>&1; echo $? > "$OUT/vf/rc"
mkdir -p "$OUT/flake"; "$BIN" sphereflake --level 2 --out "$OUT/flake/flake.json" >"$OUT/flake/stdout" 2>&1; echo $? >"$OUT/flake/rc"
mkdir -p "$OUT/study"; "$BIN" study --quick --quiet --out "$OUT/study" >"$OUT/study/stdout" 2>&1; echo $? >"$OUT/study/rc"
for bad in data/test/*.json data/test/*.obj; do n=bad-$(basename $bad); mkdir -p "$OUT/$n"; "$BIN" solve $bad --out "$OUT/$n" --quiet >"$OUT/$n/stdout" 2>"$OUT/$n/stderr"; echo $? >"$OUT/$n/rc"; done
