#!/usr/bin/env bash
# Stop the Slurm test cluster that scripts/slurm/start.sh started in
# STATE_DIR: cancel its jobs, then stop slurmd, slurmctld and munged (in that
# order, by the pids in STATE_DIR's pid files; nothing else is signalled).
#
#   scripts/slurm/stop.sh STATE_DIR
#
# Succeeds (and says so) when nothing is running. Leaves STATE_DIR in place.
# Tested with Slurm 22.05.8 and MUNGE 0.5.15 on Debian 12 (bookworm).
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
# shellcheck source-path=SCRIPTDIR source=common.sh
source "$here/common.sh"

state_dir="$(abs_state_dir "$@")"
set_paths "$state_dir"
[[ -d "$S" ]] || die "no such STATE_DIR: $S"

export SLURM_CONF="$CONF"

# Jobs' processes run under slurmstepd, which outlives slurmd; cancel the
# jobs while slurmctld can still reach slurmd, so no job is left running.
if pid_alive "$CTLD_PID" slurmctld && pid_alive "$SLURMD_PID" slurmd &&
    scontrol ping 2>/dev/null | grep -q 'is UP'; then
    jobs="$(squeue -h -o %i 2>/dev/null || true)"
    if [[ -n "$jobs" ]]; then
        say "cancelling jobs: $(echo "$jobs" | tr '\n' ' ')"
        mapfile -t ids < <(squeue -h -o %A 2>/dev/null | sort -u)
        scancel --full "${ids[@]}" 2>/dev/null || true
        for ((i = 0; i < 150; i++)); do
            [[ -z "$(squeue -h -o %i 2>/dev/null || true)" ]] && break
            sleep 0.2
        done
        left="$(squeue -h -o %i 2>/dev/null || true)"
        [[ -z "$left" ]] || say "WARNING: jobs still listed after 30 s: $(echo "$left" | tr '\n' ' ')"
    fi
fi

any=0
for entry in "$SLURMD_PID:slurmd" "$CTLD_PID:slurmctld" "$MUNGE_PID:munged"; do
    pidfile="${entry%%:*}" name="${entry#*:}"
    if pid_alive "$pidfile" "$name"; then
        any=1
        stop_daemon "$pidfile" "$name"
    else
        rm -f -- "$pidfile"
    fi
done
((any)) || say "nothing was running in $S"
