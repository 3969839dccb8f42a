#!/usr/bin/env bash
# Smoke test of the single-machine Slurm harness: start a cluster in a fresh
# temporary STATE_DIR, run job arrays through it, check every task's output
# and exit status, stop it. Exits 0 only if all of that worked; otherwise
# non-zero with the reason (and the daemon log tails).
#
#   scripts/slurm/smoke.sh            # as root; KEEP=1 keeps the STATE_DIR
#
# Waiting for an array job and reading each task's exit status without
# accounting (there is no slurmdbd, so no sacct) — three ways, all used below:
#
#   1. sbatch --wait: works without accounting (it polls slurmctld). For an
#      array it returns once every task has ended, with the highest exit code
#      of any task (0 only if all succeeded). It has no timeout of its own:
#      bound it with timeout(1).
#        timeout 600 sbatch --wait --parsable --array=0-3 job.sh; rc=$?
#   2. Poll: the job is done when `squeue -h -j JOBID` lists nothing and
#      `scontrol -o show job JOBID` shows one record per task, each in a
#      final state; that record's ExitCode=CODE:SIGNAL is the task's exit
#      status (see array_status/wait_array below). slurmctld keeps finished
#      jobs for MinJobAge (600 s in start.sh's slurm.conf), so read them
#      within that.
#   3. STATE_DIR/log/jobcomp.txt (JobCompType=jobcomp/filetxt): one line per
#      finished job or array task, with ArrayJobId=, ArrayTaskId=, JobState=
#      and ExitCode=, kept for good.
#
# Tested with Slurm 22.05.8 and MUNGE 0.5.15 on Debian 12 (bookworm).
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
# shellcheck source-path=SCRIPTDIR source=common.sh
source "$here/common.sh"

now() { date +%s.%N; }
elapsed() { awk -v a="$1" -v b="$(now)" 'BEGIN { printf "%.1f", b - a }'; }
t_all="$(now)"

state_dir="$(mktemp -d /tmp/slurm-smoke.XXXXXX)"
set_paths "$state_dir"
started=0
finish() {
    local rc=$?
    trap - EXIT
    if ((started)); then
        local t_stop
        t_stop="$(now)"
        if "$here/stop.sh" "$S"; then
            say "stop: $(elapsed "$t_stop") s"
        else
            say "stop.sh failed"
            ((rc != 0)) || rc=1
        fi
    fi
    if ((rc == 0)) && [[ "${KEEP:-0}" != 1 ]]; then
        rm -rf -- "$S"
    else
        say "state kept in $S"
    fi
    if ((rc == 0)); then
        say "smoke: PASS in $(elapsed "$t_all") s"
    else
        say "smoke: FAIL (exit $rc)"
    fi
    exit "$rc"
}
trap finish EXIT

t0="$(now)"
started=1
"$here/start.sh" "$S"
say "start.sh (install included when it ran): $(elapsed "$t0") s"

# A second start on the same STATE_DIR must be a successful no-op.
"$here/start.sh" "$S" 2>/dev/null || die "start.sh is not idempotent: the second call failed"

# shellcheck source=/dev/null
source "$ENV_SH"
LOGS_ON_ERROR=1
out="$S/out"
mkdir -p "$out"

# array_status JOBID: one line "TASK_ID STATE EXIT_CODE" per record that
# slurmctld holds for array JOBID, sorted by task id. A pending remainder of
# the array shows as one record whose TASK_ID is a range such as "2-3".
array_status() {
    scontrol -o show job "$1" 2>/dev/null | awk '{
        id = st = ec = ""
        for (i = 1; i <= NF; i++) {
            eq = index($i, "="); k = substr($i, 1, eq - 1); v = substr($i, eq + 1)
            if (k == "ArrayTaskId") id = v
            else if (k == "JobState") st = v
            else if (k == "ExitCode") ec = v
        }
        if (id != "") print id, st, ec
    }' | sort -n
}

# wait_array JOBID NTASKS TIMEOUT_S: wait until the array's NTASKS tasks have
# all ended (whatever their exit status); fail after TIMEOUT_S seconds.
wait_array() {
    local job="$1" n="$2" deadline=$((SECONDS + $3)) status
    while ((SECONDS < deadline)); do
        if [[ -z "$(squeue -h -j "$job" -o %i 2>/dev/null)" ]]; then
            status="$(array_status "$job")"
            if [[ "$(wc -l <<<"$status")" == "$n" ]] &&
                ! awk '$2 !~ /^(COMPLETED|FAILED|CANCELLED|TIMEOUT|NODE_FAIL|OUT_OF_MEMORY|PREEMPTED|BOOT_FAIL|DEADLINE)$/ { bad = 1 }
                       END { exit !bad }' <<<"$status"; then
                return 0
            fi
        fi
        sleep 0.5
    done
    say "array $job after $3 s:"
    array_status "$job" >&2 || true
    squeue -j "$job" >&2 2>&1 || true
    die "array job $job did not finish within $3 s"
}

# --- 1. The 4-task array, waited for by polling. ---
t0="$(now)"
# shellcheck disable=SC2016  # expanded by the job's shell, not here
job="$(sbatch --parsable --array=0-3 --time=5 --output="$out/task_%a.out" \
    --wrap 'echo "task $SLURM_ARRAY_TASK_ID of $SLURM_ARRAY_TASK_COUNT"')"
job="${job%%;*}"
[[ "$job" =~ ^[0-9]+$ ]] || die "sbatch printed '$job', not a job id"
wait_array "$job" 4 120
status="$(array_status "$job")"
expected_status="$(printf '%s COMPLETED 0:0\n' 0 1 2 3)"
[[ "$status" == "$expected_status" ]] ||
    die "array $job task states (task state exit:signal) are"$'\n'"$status"$'\n'"expected"$'\n'"$expected_status"
for t in 0 1 2 3; do
    f="$out/task_$t.out"
    [[ -f "$f" ]] || die "missing output $f"
    got="$(cat "$f")"
    [[ "$got" == "task $t of 4" ]] || die "$f holds '$got', expected 'task $t of 4'"
done
say "array $job: 4 tasks COMPLETED 0:0, outputs correct ($(elapsed "$t0") s, polled)"

# --- 2. sbatch --wait on an array in which task 2 exits 3. ---
cat >"$out/job.sh" <<'EOF'
#!/bin/bash
echo "task $SLURM_ARRAY_TASK_ID of $SLURM_ARRAY_TASK_COUNT"
if [ "$SLURM_ARRAY_TASK_ID" = 2 ]; then exit 3; fi
EOF
t0="$(now)"
set +e
job2="$(timeout 120 sbatch --wait --parsable --array=0-3 --time=5 \
    --output="$out/wait_%a.out" "$out/job.sh")"
rc=$?
set -e
job2="${job2%%;*}"
[[ "$job2" =~ ^[0-9]+$ ]] || die "sbatch --wait printed '$job2', not a job id (exit $rc)"
((rc != 124)) || die "sbatch --wait did not return within 120 s"
((rc == 3)) || die "sbatch --wait returned $rc, expected 3 (the highest task exit code)"
status="$(array_status "$job2")"
expected_status="$(printf '0 COMPLETED 0:0\n1 COMPLETED 0:0\n2 FAILED 3:0\n3 COMPLETED 0:0')"
[[ "$status" == "$expected_status" ]] ||
    die "array $job2 task states are"$'\n'"$status"$'\n'"expected"$'\n'"$expected_status"
for t in 0 1 2 3; do
    got="$(cat "$out/wait_$t.out" 2>/dev/null || true)"
    [[ "$got" == "task $t of 4" ]] || die "$out/wait_$t.out holds '$got', expected 'task $t of 4'"
done
say "array $job2: sbatch --wait returned 3; tasks 0,1,3 COMPLETED 0:0, task 2 FAILED 3:0 ($(elapsed "$t0") s)"

# --- 3. The job-completion file records the same exit codes. ---
comp="$(awk -v j="$job2" '{
        a = t = ec = ""
        for (i = 1; i <= NF; i++) {
            eq = index($i, "="); k = substr($i, 1, eq - 1); v = substr($i, eq + 1)
            if (k == "ArrayJobId") a = v
            else if (k == "ArrayTaskId") t = v
            else if (k == "ExitCode") ec = v
        }
        if (a == j) print t, ec
    }' "$JOBCOMP" | sort -n)"
[[ "$comp" == "$(printf '0 0:0\n1 0:0\n2 3:0\n3 0:0')" ]] ||
    die "$JOBCOMP has for array $job2:"$'\n'"$comp"
say "jobcomp.txt: exit codes of array $job2 recorded"
