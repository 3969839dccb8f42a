# shellcheck shell=bash disable=SC2034  # variables are used by the sourcing scripts
# Shared helpers for scripts/slurm/{start,stop,smoke}.sh. Sourced, not run.
#
# State directory layout (everything the harness creates lives here):
#   STATE_DIR/slurm.conf          generated Slurm config (SLURM_CONF points here)
#   STATE_DIR/env.sh              `source` it to point sbatch/squeue/... at this cluster
#   STATE_DIR/munge/              munge key, socket, pid, log, PRNG seed
#   STATE_DIR/ctld/               slurmctld StateSaveLocation
#   STATE_DIR/spool/              slurmd SlurmdSpoolDir
#   STATE_DIR/log/                slurmctld.log, slurmd.log, jobcomp.txt
#   STATE_DIR/run/                slurmctld.pid, slurmd.pid
#
# Tested with Slurm 22.05.8 (Debian 12 package slurm-wlm 22.05.8-4+deb12u3)
# and MUNGE 0.5.15 (munge 0.5.15-2+deb12u1), as root, without systemd.

# The daemons live in /usr/sbin, which a non-login shell's PATH may lack.
case ":$PATH:" in *:/usr/sbin:*) ;; *) PATH="/usr/sbin:/sbin:$PATH" ;; esac
export PATH

# Ports of this harness's slurmctld and slurmd (Slurm's defaults); override
# to run next to another Slurm on the same machine.
CTLD_PORT="${SLURM_HARNESS_CTLD_PORT:-6817}"
SLURMD_PORT="${SLURM_HARNESS_SLURMD_PORT:-6818}"

# Print an error to stderr and exit non-zero; with LOGS_ON_ERROR=1 (and the
# paths set) the daemon log tails follow, so a failure always says why.
LOGS_ON_ERROR=0
die() {
    echo "slurm-harness: ERROR: $*" >&2
    if [[ "$LOGS_ON_ERROR" == 1 ]]; then
        show_logs
    fi
    exit 1
}

# Print to stderr (the scripts' stdout is kept for values a caller may capture).
say() {
    echo "slurm-harness: $*" >&2
}

# Absolute path of STATE_DIR (need not exist yet).
abs_state_dir() {
    [[ $# -eq 1 && -n "$1" ]] || die "usage: $(basename "$0") STATE_DIR"
    realpath -m -- "$1"
}

# Set the per-STATE_DIR paths as globals.
set_paths() {
    S="$1"
    CONF="$S/slurm.conf"
    ENV_SH="$S/env.sh"
    MUNGE_DIR="$S/munge"
    MUNGE_KEY="$MUNGE_DIR/munge.key"
    MUNGE_SOCKET="$MUNGE_DIR/munge.socket"
    MUNGE_PID="$MUNGE_DIR/munged.pid"
    MUNGE_LOG="$MUNGE_DIR/munged.log"
    MUNGE_SEED="$MUNGE_DIR/munged.seed"
    CTLD_STATE="$S/ctld"
    SPOOL="$S/spool"
    LOG_DIR="$S/log"
    RUN_DIR="$S/run"
    CTLD_LOG="$LOG_DIR/slurmctld.log"
    SLURMD_LOG="$LOG_DIR/slurmd.log"
    JOBCOMP="$LOG_DIR/jobcomp.txt"
    CTLD_PID="$RUN_DIR/slurmctld.pid"
    SLURMD_PID="$RUN_DIR/slurmd.pid"
}

# running PID: true if PID is a process that has not exited. A zombie counts
# as exited: the daemons are not our children, so whether and when their
# parent reaps them is not ours to wait for.
running() {
    local stat
    stat="$(cat "/proc/$1/stat" 2>/dev/null)" || return 1
    stat="${stat##*) }"
    [[ "${stat:0:1}" != Z ]]
}

# pid_alive PIDFILE NAME: true if PIDFILE names a running process whose
# command is NAME (guards against a stale pid file whose pid was reused).
pid_alive() {
    local pidfile="$1" name="$2" pid comm
    [[ -s "$pidfile" ]] || return 1
    pid="$(tr -dc '0-9' <"$pidfile")"
    [[ -n "$pid" ]] || return 1
    running "$pid" || return 1
    comm="$(cat "/proc/$pid/comm" 2>/dev/null)" || return 1
    [[ "$comm" == "$name" ]]
}

# Print the pid in PIDFILE (call only after pid_alive).
pid_of() {
    tr -dc '0-9' <"$1"
}

# Print the last lines of every daemon log that exists.
show_logs() {
    local f
    for f in "$MUNGE_LOG" "$CTLD_LOG" "$SLURMD_LOG"; do
        if [[ -s "$f" ]]; then
            echo "----- tail -n 40 $f -----" >&2
            tail -n 40 "$f" >&2
        else
            echo "----- $f: absent or empty -----" >&2
        fi
    done
}

# port_listening PORT: true if some process listens on TCP PORT (IPv4 or IPv6).
port_listening() {
    local hex
    hex="$(printf '%04X' "$1")"
    awk -v p="$hex" 'FNR > 1 && $4 == "0A" { split($2, a, ":"); if (a[2] == p) found = 1 }
        END { exit found ? 0 : 1 }' /proc/net/tcp /proc/net/tcp6 2>/dev/null
}

# stop_daemon PIDFILE NAME: SIGTERM the daemon named in PIDFILE, wait up to
# 30 s for it to exit, then SIGKILL (with a warning). Only the pid recorded
# in PIDFILE is signalled, and only if its command is NAME.
stop_daemon() {
    local pidfile="$1" name="$2" pid i
    if ! pid_alive "$pidfile" "$name"; then
        rm -f -- "$pidfile"
        return 0
    fi
    pid="$(pid_of "$pidfile")"
    kill -TERM "$pid" 2>/dev/null || true
    for ((i = 0; i < 300; i++)); do
        running "$pid" || break
        sleep 0.1
    done
    if running "$pid"; then
        say "WARNING: $name (pid $pid) ignored SIGTERM for 30 s; sending SIGKILL"
        kill -KILL "$pid" 2>/dev/null || true
        for ((i = 0; i < 50; i++)); do
            running "$pid" || break
            sleep 0.1
        done
        ! running "$pid" || die "$name (pid $pid) survived SIGKILL"
    fi
    rm -f -- "$pidfile"
    say "stopped $name (pid $pid)"
}
