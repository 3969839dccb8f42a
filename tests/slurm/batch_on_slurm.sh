#!/usr/bin/env bash
# `radiosity batch` on a real Slurm cluster: start a one-node cluster on this
# machine (scripts/slurm/start.sh: installs slurm-wlm and munge from Debian's
# packages if missing, starts munged, slurmctld and slurmd with a generated
# slurm.conf, no cgroups), write the job-array script for
# tests/slurm/manifest.json with `radiosity batch --slurm --shards 4`, submit
# it with `sbatch --wait`, merge the four shard folders, and check the merged
# summary against the same manifest run locally in one process.
#
#   bash tests/slurm/batch_on_slurm.sh [RADIOSITY_BINARY]   # as root
#
# RADIOSITY_BINARY defaults to this checkout's target/release/radiosity.
# KEEP=1 keeps the temporary work dir (Slurm state, logs, all outputs).
# Exits 0 only if every check passed; otherwise non-zero with the reason (and, once Slurm is up,
# the slurm-*.out files and the daemon log tails). It never skips: a machine
# where Slurm cannot start fails the test.
#
# What is checked:
# - the array script exists and asks for 4 array tasks of this binary;
# - `sbatch --wait` returns 0 (the highest exit code over the array's tasks)
#   and slurmctld records 4 tasks, each COMPLETED with ExitCode 0:0;
# - task I ran shard I/4 (its slurm-*.out) and its folder shard-I holds
#   batch.json and summary.jsonl;
# - `radiosity batch merge` of the shard folders succeeds;
# - the merged summary.jsonl equals the local run's line by line, every key
#   but "timings" (a job's values do not depend on the thread count or on
#   which jobs share its process, src/batch/run.rs), every job has status
#   "ok", and both hold as many lines as the manifest has jobs (counted from
#   the manifest here, not by the program).
#
# Ports are Slurm's defaults (6817, 6818); SLURM_HARNESS_CTLD_PORT and
# SLURM_HARNESS_SLURMD_PORT move them (see scripts/slurm/README.md).
set -euo pipefail

repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
[[ $# -le 1 ]] || {
    echo "usage: $0 [RADIOSITY_BINARY]" >&2
    exit 2
}
# The binary relative to the caller's directory; the default relative to the repo.
if [[ $# == 1 ]]; then
    bin_arg="$1"
else
    bin_arg="$repo/target/release/radiosity"
fi
manifest="tests/slurm/manifest.json"
shards=4

now() { date +%s.%N; }
elapsed() { awk -v a="$1" -v b="$(now)" 'BEGIN { printf "%.1f", b - a }'; }
t_all="$(now)"

say() { echo "batch-on-slurm: $*" >&2; }

# Slurm's state dir once start.sh has been called (for the log tails), and
# whether they have been shown already (start.sh shows them when it fails).
S=""
W=""
logs_shown=0
fail() {
    say "FAIL: $*"
    if [[ -n "$W" && -d "$W/slurm" ]]; then
        local f
        for f in "$W"/slurm/slurm-*.out; do
            [[ -e "$f" ]] || continue
            echo "----- $f -----" >&2
            tail -n 60 "$f" >&2
        done
    fi
    if [[ -n "$S" && -d "$S" ]] && ((!logs_shown)); then
        # shellcheck source-path=SCRIPTDIR/../.. source=scripts/slurm/common.sh
        source "$repo/scripts/slurm/common.sh"
        set_paths "$S"
        show_logs
        if [[ -s "$JOBCOMP" ]]; then
            echo "----- $JOBCOMP -----" >&2
            cat "$JOBCOMP" >&2
        fi
    fi
    exit 1
}

[[ "$(id -u)" == 0 ]] || fail "must run as root (the harness runs slurmctld, slurmd and munged as root)"
[[ -f "$bin_arg" && -x "$bin_arg" ]] ||
    fail "no executable radiosity binary at $bin_arg (build it with cargo build --release)"
bin="$(realpath -- "$bin_arg")"
cd "$repo"
[[ -f "$manifest" ]] || fail "missing $manifest"
command -v python3 >/dev/null || fail "python3 is needed for the summary comparison"

W="$(mktemp -d /tmp/radiosity-slurm.XXXXXX)"
# munged refuses a socket below a directory that not everyone may search
# (mktemp makes it 0700); open it for search, not for listing.
chmod a+x "$W"
S="$W/state"
started=0
finish() {
    local rc=$?
    trap - EXIT
    if ((started)); then
        if ! "$repo/scripts/slurm/stop.sh" "$S"; then
            say "FAIL: scripts/slurm/stop.sh $S failed"
            ((rc != 0)) || rc=1
        fi
    fi
    if [[ "${KEEP:-0}" == 1 ]]; then
        say "work dir kept: $W"
    else
        rm -rf -- "$W"
    fi
    exit "$rc"
}
trap finish EXIT

# ------------------------------------------------------------ Slurm up --
t0="$(now)"
started=1
# start.sh reports on stderr; show it as it comes and keep a copy to read
# the install time from.
set +e
{ "$repo/scripts/slurm/start.sh" "$S" 2>&1 >&3 | tee "$W/start.log" >&2; } 3>&1
rc=${PIPESTATUS[0]}
set -e
t_start_total="$(elapsed "$t0")"
if ((rc != 0)); then
    logs_shown=1
    fail "Slurm did not start (scripts/slurm/start.sh exit $rc; its reason and log tails are above)"
fi
# start.sh says "installed slurm-wlm munge in X s" when it installed them.
t_install="$(sed -n 's/.*installed .* in \([0-9.]*\) s$/\1/p' "$W/start.log" | tail -n 1)"
if [[ -n "$t_install" ]]; then
    install_text="install ${t_install} s"
else
    install_text="install skipped (already installed)"
    t_install=0
fi
t_start="$(awk -v a="$t_start_total" -v b="$t_install" 'BEGIN { printf "%.1f", a - b }')"
# shellcheck source=/dev/null
source "$S/env.sh"
[[ -n "${SLURM_CONF:-}" ]] || fail "$S/env.sh did not set SLURM_CONF"

# ---------------------------------------------------- the array script --
"$bin" batch "$manifest" --out "$W/slurm" --slurm --shards "$shards" \
    --cpus-per-task 1 --mem 1G --time 00:10:00 ||
    fail "radiosity batch --slurm failed (exit $?)"
script="$W/slurm/batch.sbatch"
[[ -s "$script" ]] || fail "radiosity batch --slurm wrote no $script"
grep -qx "#SBATCH --array=1-$shards" "$script" ||
    fail "$script does not ask for array tasks 1-$shards:"$'\n'"$(cat "$script")"
# shellcheck disable=SC2016  # a literal ${...} in the script's text
grep -q '^export RAYON_NUM_THREADS="${SLURM_CPUS_PER_TASK' "$script" ||
    fail "$script does not size the thread pool by SLURM_CPUS_PER_TASK:"$'\n'"$(cat "$script")"
grep -qF "$bin" "$script" ||
    fail "$script does not run this binary ($bin):"$'\n'"$(cat "$script")"

# ------------------------------------------------------------ run it --
t0="$(now)"
set +e
job="$(timeout 600 sbatch --wait --parsable "$script")"
rc=$?
set -e
t_array="$(elapsed "$t0")"
job="${job%%;*}"
((rc != 124)) || fail "sbatch --wait did not return within 600 s (job ${job:-?})"
[[ "$job" =~ ^[0-9]+$ ]] || fail "sbatch printed '$job', not a job id (exit $rc)"
((rc == 0)) || fail "sbatch --wait returned $rc: a task of array job $job failed (highest exit code $rc)"

# One record per task, each COMPLETED 0:0 (kept for MinJobAge = 600 s),
# with its start and end times (1 s resolution).
records="$(scontrol -o show job "$job" 2>/dev/null | awk '{
        id = st = ec = t0 = t1 = ""
        for (i = 1; i <= NF; i++) {
            eq = index($i, "="); k = substr($i, 1, eq - 1); v = substr($i, eq + 1)
            if (k == "ArrayTaskId") id = v
            else if (k == "JobState") st = v
            else if (k == "ExitCode") ec = v
            else if (k == "StartTime") t0 = v
            else if (k == "EndTime") t1 = v
        }
        if (id != "") print id, st, ec, t0, t1
    }' | sort -n)"
status="$(cut -d' ' -f1-3 <<<"$records")"
expected="$(for ((i = 1; i <= shards; i++)); do echo "$i COMPLETED 0:0"; done)"
[[ "$status" == "$expected" ]] ||
    fail "array job $job task records (task state exit:signal):"$'\n'"$status"$'\n'"expected:"$'\n'"$expected"
# The tasks' own span, first start to last end: sbatch --wait polls
# slurmctld 2, 10, 42, 74, ... s after submitting (Slurm 22.05: the sleep
# grows 4x up to 32 s), so its return lags the array's end by up to 32 s.
first_start="$(cut -d' ' -f4 <<<"$records" | sort | head -n 1)"
last_end="$(cut -d' ' -f5 <<<"$records" | sort | tail -n 1)"
t_span=$(($(date -d "$last_end" +%s) - $(date -d "$first_start" +%s)))

for ((i = 1; i <= shards; i++)); do
    d="$W/slurm/shard-$i"
    for f in batch.json summary.jsonl; do
        [[ -s "$d/$f" ]] || fail "task $i left no $d/$f"
    done
    out="$W/slurm/slurm-${job}_$i.out"
    [[ -f "$out" ]] || fail "no output file $out for task $i"
    grep -q "of shard $i/$shards:" "$out" ||
        fail "task $i's output does not report shard $i/$shards:"$'\n'"$(cat "$out")"
done

# ------------------------------------------------------ merge, local --
t0="$(now)"
"$bin" batch merge "$W"/slurm/shard-* --out "$W/merged" ||
    fail "radiosity batch merge failed (exit $?)"
t_merge="$(elapsed "$t0")"

t0="$(now)"
"$bin" batch "$manifest" --out "$W/local" --quiet ||
    fail "the local run of $manifest failed (exit $?)"
t_local="$(elapsed "$t0")"

# ----------------------------------------------------------- compare --
set +e
verdict="$(python3 - "$manifest" "$W/merged/summary.jsonl" "$W/local/summary.jsonl" 2>&1 <<'EOF'
import json
import sys

manifest_path, merged_path, local_path = sys.argv[1:4]
with open(manifest_path) as f:
    manifest = json.load(f)
# Jobs of the manifest counted here from its structure (settings x finishes x
# schemes per scene, one of each when absent), independently of the program.
expected = 0
for scene in manifest["scenes"]:
    if "jobs" in scene:
        expected += len(scene["jobs"])
    else:
        expected += (len(scene.get("settings") or [{}]) * len(scene.get("finishes") or [{}])
                     * len(scene["schemes"]))


def lines(path):
    with open(path) as f:
        out = []
        for n, text in enumerate(f, 1):
            v = json.loads(text)
            if not isinstance(v, dict) or "timings" not in v:
                sys.exit(f"{path}:{n}: not a summary line with timings")
            del v["timings"]
            out.append(v)
        return out


merged, local = lines(merged_path), lines(local_path)
problems = []
if len(merged) != expected or len(local) != expected:
    problems.append(f"job counts: merged {len(merged)}, local {len(local)}, manifest {expected}")
for n, (m, l) in enumerate(zip(merged, local), 1):
    if m != l:
        keys = sorted(k for k in set(m) | set(l) if m.get(k) != l.get(k))
        problems.append(f"line {n} ({l.get('job')}): differs in {', '.join(keys)}")
    if m.get("status") != "ok":
        problems.append(f"line {n} ({m.get('job')}): status {m.get('status')!r}, error {m.get('error')!r}")
if problems:
    sys.exit("\n".join(problems))
print(f"{expected} jobs, merged == local except timings")
EOF
)"
rc=$?
set -e
((rc == 0)) || fail "merged summary does not match the local run:"$'\n'"$verdict"

say "PASS: $verdict; ${install_text}, start ${t_start} s, array ${t_array} s by sbatch --wait ($shards tasks of job $job ran in ${t_span} s), merge ${t_merge} s, local run ${t_local} s, total $(elapsed "$t_all") s"
