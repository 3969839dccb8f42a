#!/usr/bin/env bash
# Start a single-machine Slurm cluster (munged + slurmctld + slurmd) whose
# config, state, logs and pid files all live in STATE_DIR.
#
#   scripts/slurm/start.sh STATE_DIR      # as root
#   source STATE_DIR/env.sh               # sets SLURM_CONF for sbatch & co
#   ...
#   scripts/slurm/stop.sh STATE_DIR
#
# Installs slurm-wlm and munge from Debian's apt registry if missing. Needs
# no systemd and no cgroups. Exits 0 only when the node reports idle (or is
# already running jobs); otherwise exits non-zero with the reason and the
# tails of the daemon logs. Running it again on a STATE_DIR whose daemons
# are up is a no-op that succeeds.
#
# Tested with Slurm 22.05.8 and MUNGE 0.5.15 on Debian 12 (bookworm).
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
# shellcheck source-path=SCRIPTDIR source=common.sh
source "$here/common.sh"

state_dir="$(abs_state_dir "$@")"
set_paths "$state_dir"

[[ "$(id -u)" == 0 ]] || die "must run as root (SlurmUser=root, SlurmdUser=root)"

# Wall-clock seconds since the epoch, with decimals, for the timings.
now() { date +%s.%N; }
elapsed() { awk -v a="$1" -v b="$(now)" 'BEGIN { printf "%.1f", b - a }'; }

# ---------------------------------------------------------------- install --
needed_cmds=(munged munge unmunge slurmctld slurmd sbatch squeue sinfo scontrol scancel)
missing_cmds() {
    local c
    for c in "${needed_cmds[@]}"; do
        command -v "$c" >/dev/null 2>&1 || echo "$c"
    done
}

install_packages() {
    local log="$1" t0 made_policy=0
    t0="$(now)"
    export DEBIAN_FRONTEND=noninteractive
    # The packages' postinst scripts would start system-wide daemons through
    # invoke-rc.d (with /etc/slurm/slurm.conf, which does not exist); a
    # policy-rc.d that exits 101 tells invoke-rc.d not to. This machine's
    # image already has one; make a temporary one where it is missing.
    if [[ ! -e /usr/sbin/policy-rc.d ]]; then
        printf '#!/bin/sh\nexit 101\n' >/usr/sbin/policy-rc.d
        chmod 0755 /usr/sbin/policy-rc.d
        made_policy=1
    fi
    # The lock timeout makes apt wait for another apt/dpkg on this shared
    # machine instead of failing at once.
    local pkgs=(slurm-wlm munge) ok=0
    if apt-get install -y -q -o DPkg::Lock::Timeout=300 --no-install-recommends "${pkgs[@]}" >"$log" 2>&1; then
        ok=1
    else
        # A fresh machine may have no (or stale) package lists.
        say "apt-get install failed without a fresh package list; running apt-get update"
        if apt-get update -q -o DPkg::Lock::Timeout=300 >>"$log" 2>&1 &&
            apt-get install -y -q -o DPkg::Lock::Timeout=300 --no-install-recommends "${pkgs[@]}" >>"$log" 2>&1; then
            ok=1
        fi
    fi
    if [[ "$made_policy" == 1 ]]; then
        rm -f /usr/sbin/policy-rc.d
    fi
    if [[ "$ok" != 1 ]]; then
        grep -E '^(E|W):|rror' "$log" >&2 || tail -n 30 "$log" >&2
        die "could not install ${pkgs[*]} (full log: $log)"
    fi
    say "installed ${pkgs[*]} in $(elapsed "$t0") s"
}

mkdir -p "$S"
# munged requires every directory above its socket to be searchable by all
# ("Socket is inaccessible: execute permissions for all required"); mktemp -d
# makes 0700 directories, so open STATE_DIR for search (not for listing).
chmod a+x "$S"
mkdir -p "$MUNGE_DIR" "$CTLD_STATE" "$SPOOL" "$LOG_DIR" "$RUN_DIR"
chmod 0755 "$MUNGE_DIR"

if [[ -n "$(missing_cmds)" ]]; then
    say "missing: $(missing_cmds | tr '\n' ' ')-> installing slurm-wlm and munge"
    install_packages "$LOG_DIR/apt.log"
    [[ -z "$(missing_cmds)" ]] ||
        die "still missing after install: $(missing_cmds | tr '\n' ' ')"
else
    say "install: skipped (slurm-wlm and munge already installed)"
fi
say "$(slurmd -V) ($(munged -V 2>&1 | head -n 1))"

LOGS_ON_ERROR=1
set -E
trap 'die "command failed (line $LINENO): $BASH_COMMAND"' ERR
t_start="$(now)"

# ------------------------------------------------------------------ munge --
munge_ok() {
    munge -n -S "$MUNGE_SOCKET" 2>/dev/null | unmunge -S "$MUNGE_SOCKET" >/dev/null 2>&1
}

# Processes this invocation started; on failure they are stopped again so a
# failed start leaves nothing of its own running.
started=()
cleanup_on_failure() {
    local rc=$? i entry
    if [[ $rc != 0 ]]; then
        # Newest first: slurmd, slurmctld, then the munged they talk to.
        for ((i = ${#started[@]} - 1; i >= 0; i--)); do
            entry="${started[i]}"
            stop_daemon "${entry%%:*}" "${entry#*:}" || true
        done
    fi
}
trap cleanup_on_failure EXIT

if pid_alive "$MUNGE_PID" munged; then
    munge_ok || die "munged (pid $(pid_of "$MUNGE_PID")) is running but 'munge -n | unmunge' fails"
    say "munged already running (pid $(pid_of "$MUNGE_PID"))"
else
    if [[ ! -s "$MUNGE_KEY" ]]; then
        # A private key for this STATE_DIR only (not /etc/munge/munge.key):
        # 1 KiB from the kernel CSPRNG, as the MUNGE docs allow; munged
        # runs as root here, so root owns it with mode 0400.
        (umask 0277 && dd if=/dev/urandom of="$MUNGE_KEY" bs=1024 count=1 status=none)
    fi
    chown root:root "$MUNGE_KEY"
    chmod 0400 "$MUNGE_KEY"
    # munged runs as root (not as the munge user) because STATE_DIR may be
    # anywhere, e.g. under a 0700 directory the munge user cannot enter;
    # MUNGE 0.5.15 permits root. It daemonises and has its socket bound by
    # the time it returns.
    munged --socket="$MUNGE_SOCKET" --key-file="$MUNGE_KEY" \
        --pid-file="$MUNGE_PID" --log-file="$MUNGE_LOG" --seed-file="$MUNGE_SEED" \
        </dev/null >>"$MUNGE_LOG" 2>&1 ||
        die "munged failed to start"
    pid_alive "$MUNGE_PID" munged || die "munged exited right after starting"
    started+=("$MUNGE_PID:munged")
    for ((i = 0; i < 50; i++)); do
        munge_ok && break
        sleep 0.1
    done
    munge_ok || die "'munge -n | unmunge' fails against $MUNGE_SOCKET"
    say "munged started (pid $(pid_of "$MUNGE_PID")); munge -n | unmunge: Success"
fi

# ------------------------------------------------------------- slurm.conf --
host="$(hostname -s)"
[[ -n "$host" ]] || die "hostname -s is empty"
# nproc honours OMP_NUM_THREADS/OMP_THREAD_LIMIT; the node's CPU count must not.
cpus="$(env -u OMP_NUM_THREADS -u OMP_THREAD_LIMIT nproc)"
mem_mib=$(($(awk '/^MemTotal:/ { print $2 }' /proc/meminfo) / 1024))
# RealMemory must not exceed what slurmd measures, or slurmd registers the
# node as INVAL; leave 5% (at least 256 MiB) for the OS and the daemons.
margin=$((mem_mib / 20 > 256 ? mem_mib / 20 : 256))
real_mem=$((mem_mib - margin))
((real_mem > 0)) || die "MemTotal ${mem_mib} MiB is too small"

new_conf="$(
    cat <<EOF
# Generated by scripts/slurm/start.sh for a single-machine test cluster.
# Tested with Slurm 22.05.8. Do not edit: start.sh rewrites it.
ClusterName=harness
# The node's own short hostname, reached on loopback so no traffic leaves
# the machine whatever the hostname resolves to.
SlurmctldHost=${host}(127.0.0.1)
SlurmctldPort=${CTLD_PORT}
SlurmdPort=${SLURMD_PORT}
# Daemons and jobs run as root: no slurm user or file ownership to set up.
SlurmUser=root
SlurmdUser=root
# MUNGE is the only auth plugin Debian ships; point both the auth and the
# job-credential plugins at this STATE_DIR's own munged, not the system one.
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=${MUNGE_SOCKET}
StateSaveLocation=${CTLD_STATE}
SlurmdSpoolDir=${SPOOL}
SlurmctldLogFile=${CTLD_LOG}
SlurmdLogFile=${SLURMD_LOG}
SlurmctldPidFile=${CTLD_PID}
SlurmdPidFile=${SLURMD_PID}
SlurmctldDebug=info
SlurmdDebug=info
# No cgroups: track job processes through /proc parent links and bind no
# tasks, so neither daemon loads a cgroup plugin or reads cgroup.conf.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
# No slurmdbd, hence no sacct; completed jobs stay visible to
# 'scontrol show job' for MinJobAge seconds, and each job (and array task)
# is also appended to a text file with its exit code.
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/filetxt
JobCompLoc=${JOBCOMP}
MinJobAge=600
# Schedule a submitted batch job, or the next tasks of an array when others
# end, at once rather than up to batch_sched_delay (default 3 s) later:
# with the default, a 4-task array on 2 CPUs took 6 s for 2 waves of no-ops.
SchedulerParameters=batch_sched_delay=0
MpiDefault=none
SwitchType=switch/none
# Schedule single CPUs, so one node runs up to CPUs one-CPU tasks at once.
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
# A node that was DOWN (e.g. slurmd restarted) returns as soon as it
# registers with a valid configuration.
ReturnToService=2
# Keep the configured CPUs/RealMemory even if hwloc reports a different
# socket/core layout (sandboxed kernels do), instead of marking the node
# INVAL; the man page calls this option one for testing.
SlurmdParameters=config_overrides
# There is no mail on this machine; without this slurmctld warns that
# /bin/mail is missing.
MailProg=/bin/true
NodeName=${host} NodeAddr=127.0.0.1 CPUs=${cpus} RealMemory=${real_mem} State=UNKNOWN
PartitionName=debug Nodes=${host} Default=YES MaxTime=INFINITE State=UP
EOF
)"

ctld_up=0 slurmd_up=0
pid_alive "$CTLD_PID" slurmctld && ctld_up=1
pid_alive "$SLURMD_PID" slurmd && slurmd_up=1
if [[ -f "$CONF" ]] && [[ "$(cat "$CONF")" != "$new_conf" ]] && ((ctld_up || slurmd_up)); then
    die "Slurm daemons are running from $S with a different slurm.conf; run scripts/slurm/stop.sh $S first"
fi
if [[ ! -f "$CONF" ]] || [[ "$(cat "$CONF")" != "$new_conf" ]]; then
    printf '%s\n' "$new_conf" >"$CONF.tmp"
    mv -f "$CONF.tmp" "$CONF"
fi
export SLURM_CONF="$CONF"

{
    echo "# Generated by scripts/slurm/start.sh: source it to use the test cluster."
    printf 'export SLURM_CONF=%q\n' "$CONF"
    printf 'export SLURM_HARNESS_STATE_DIR=%q\n' "$S"
} >"$ENV_SH"

# ---------------------------------------------------------------- daemons --
ctld_ping() { scontrol ping 2>/dev/null | grep -q 'is UP'; }

if ((ctld_up)); then
    say "slurmctld already running (pid $(pid_of "$CTLD_PID"))"
else
    ! port_listening "$CTLD_PORT" ||
        die "TCP port $CTLD_PORT is taken by another process (another Slurm?); set SLURM_HARNESS_CTLD_PORT"
    # Daemonises; its own output goes to SlurmctldLogFile.
    slurmctld -f "$CONF" </dev/null >>"$LOG_DIR/slurmctld.stdout" 2>&1 ||
        die "slurmctld failed to start"
    for ((i = 0; i < 100; i++)); do
        pid_alive "$CTLD_PID" slurmctld && break
        sleep 0.1
    done
    pid_alive "$CTLD_PID" slurmctld || die "slurmctld exited right after starting"
    started+=("$CTLD_PID:slurmctld")
    say "slurmctld started (pid $(pid_of "$CTLD_PID"))"
fi
for ((i = 0; i < 300; i++)); do
    ctld_ping && break
    pid_alive "$CTLD_PID" slurmctld || die "slurmctld died while starting"
    sleep 0.1
done
ctld_ping || die "slurmctld does not answer 'scontrol ping' after 30 s"

if ((slurmd_up)); then
    say "slurmd already running (pid $(pid_of "$SLURMD_PID"))"
else
    ! port_listening "$SLURMD_PORT" ||
        die "TCP port $SLURMD_PORT is taken by another process (another Slurm?); set SLURM_HARNESS_SLURMD_PORT"
    slurmd -f "$CONF" </dev/null >>"$LOG_DIR/slurmd.stdout" 2>&1 ||
        die "slurmd failed to start"
    for ((i = 0; i < 100; i++)); do
        pid_alive "$SLURMD_PID" slurmd && break
        sleep 0.1
    done
    pid_alive "$SLURMD_PID" slurmd || die "slurmd exited right after starting"
    started+=("$SLURMD_PID:slurmd")
    say "slurmd started (pid $(pid_of "$SLURMD_PID"))"
fi

# Wait (at most 60 s) for the node to be usable. A freshly started node goes
# UNKNOWN -> IDLE on registration; DOWN or DRAINED ones are resumed.
deadline=$((SECONDS + 60))
last_resume=0
state=""
while ((SECONDS < deadline)); do
    pid_alive "$CTLD_PID" slurmctld || die "slurmctld died while waiting for the node"
    pid_alive "$SLURMD_PID" slurmd || die "slurmd died while waiting for the node"
    state="$(sinfo -h -n "$host" -o %T 2>/dev/null | head -n 1 || true)"
    case "$state" in
    idle | mixed | allocated | completing) break ;;
    down | drained | draining | drain | fail | invalid | invalid_reg)
        # '*' (not responding) is not in these: resuming such a node fails.
        if ((SECONDS - last_resume >= 5)); then
            say "node $host is '$state'; resuming it"
            scontrol update nodename="$host" state=resume >&2 2>&1 || true
            last_resume=$SECONDS
        fi
        ;;
    esac
    sleep 0.2
done
case "$state" in
idle | mixed | allocated | completing) ;;
*)
    sinfo -R >&2 2>&1 || true
    die "node $host is '${state:-unknown}' (not idle) after 60 s"
    ;;
esac

trap - ERR
say "node $host is $state (${cpus} CPUs, RealMemory=${real_mem} MiB); daemons ready in $(elapsed "$t_start") s"
say "use it with: source $ENV_SH"
