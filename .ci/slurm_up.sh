#!/usr/bin/env bash
# Start a single-node SLURM on localhost for the cluster test (idempotent).
#
# Installs slurm-wlm and munge with apt-get when they are missing (needs root), writes
# /etc/slurm/slurm.conf (refusing to overwrite one it did not write), starts munged, slurmctld
# and slurmd (node "localhost") with PID files in the state directory, and waits until `sinfo`
# reports the node idle. A cluster this script started earlier that still answers is reused.
#
# Usage: .ci/slurm_up.sh            (state dir: $SPECTROPOL_SLURM_DIR or /tmp/spectropol-slurm;
#                                   node memory: $SPECTROPOL_SLURM_MEM_MB, default 4000)
# Stdout (machine readable, one KEY=VALUE a line): SLURM_CONF=<path>, STARTED=<0|1>.
# Progress and timings go to stderr. Exit status: 0 up, 2 cannot start (reason on stderr).
# Stop with .ci/slurm_down.sh (by PID).
set -euo pipefail

STATE="${SPECTROPOL_SLURM_DIR:-/tmp/spectropol-slurm}"
# The compiled-in default path: the executor's job step strips SLURM_CONF from the nested srun's
# environment, so the config must be where srun looks without it.
CONF="${SPECTROPOL_SLURM_CONF:-/etc/slurm/slurm.conf}"
MARK="# Written by .ci/slurm_up.sh"
WAIT_S="${SPECTROPOL_SLURM_WAIT_S:-60}"
MEM_MB="${SPECTROPOL_SLURM_MEM_MB:-4000}"  # node RealMemory: the largest mem_mb a job may ask
export SLURM_CONF="$CONF"

log() { echo "slurm_up: $*" >&2; }
fail() { log "cannot start SLURM: $*"; exit 2; }
now() { date +%s.%N; }
elapsed() { awk -v a="$1" -v b="$(now)" 'BEGIN { printf "%.2f", b - a }'; }

node_state() { timeout 5 sinfo -h -N -n localhost -o %T 2>/dev/null; }
node_idle() { node_state | grep -qx 'idle'; }
node_up() { node_state | grep -qxE 'idle|mixed|allocated|completing'; }

report() {
    echo "SLURM_CONF=$CONF"
    echo "STARTED=$1"
    if [[ -n "${GITHUB_ENV:-}" ]]; then echo "SLURM_CONF=$CONF" >>"$GITHUB_ENV"; fi
}

alive() { [[ -f "$1" ]] && kill -0 "$(cat "$1")" 2>/dev/null; }

if [[ -f "$CONF" ]] && alive "$STATE/slurmctld.pid" && alive "$STATE/slurmd.pid" && node_up; then
    log "reusing the running cluster ($CONF)"
    report 0
    exit 0
fi

t_start=$(now)
# --- install -------------------------------------------------------------------------------
if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null \
    || ! command -v munged >/dev/null; then
    [[ "$(id -u)" == 0 ]] || fail "slurm-wlm/munge are not installed and this is not root"
    command -v apt-get >/dev/null || fail "slurm-wlm/munge are not installed and apt-get is absent"
    t0=$(now)
    log "installing slurm-wlm munge with apt-get"
    export DEBIAN_FRONTEND=noninteractive
    { apt-get update -qq && apt-get install -y -qq --no-install-recommends slurm-wlm munge; } \
        >"${TMPDIR:-/tmp}/spectropol-slurm-apt.log" 2>&1 \
        || fail "apt-get install failed (see ${TMPDIR:-/tmp}/spectropol-slurm-apt.log)"
    log "installed in $(elapsed "$t0") s"
fi
[[ "$(id -u)" == 0 ]] || fail "starting munged/slurmctld/slurmd needs root"

# --- configuration -------------------------------------------------------------------------
t0=$(now)
# daemons of an earlier run that no longer answer: stop them by their PID files
bash "$(dirname "$0")/slurm_down.sh"
if [[ -f "$CONF" ]] && ! grep -qxF "$MARK" "$CONF"; then
    fail "$CONF exists and was not written by this script (a site SLURM?); not overwriting"
fi
mkdir -p "$STATE" "$(dirname "$CONF")"
rm -rf "$STATE/ctld" "$STATE/spool"
mkdir -p "$STATE/ctld" "$STATE/spool"
cat >"$CONF" <<EOF
$MARK
# One node on localhost, no accounting, no cgroups; state and logs in $STATE.
ClusterName=spectropol
SlurmctldHost=localhost
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=$STATE/ctld
SlurmdSpoolDir=$STATE/spool
SlurmctldPidFile=$STATE/slurmctld.pid
SlurmdPidFile=$STATE/slurmd.pid
SlurmctldLogFile=$STATE/slurmctld.log
SlurmdLogFile=$STATE/slurmd.log
SlurmctldPort=6817
SlurmdPort=6818
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
ReturnToService=2
# finished jobs stay visible to squeue for MinJobAge seconds (the executor polls squeue)
MinJobAge=600
NodeName=localhost NodeAddr=127.0.0.1 CPUs=2 RealMemory=$MEM_MB State=UNKNOWN
PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP
EOF

# --- daemons -------------------------------------------------------------------------------
if [[ -S /run/munge/munge.socket.2 ]] \
    && timeout 3 munge -n 2>/dev/null | timeout 3 unmunge >/dev/null 2>&1; then
    log "reusing the running munged"
else
    mkdir -p /run/munge /var/log/munge /var/lib/munge
    [[ -f /etc/munge/munge.key ]] || fail "/etc/munge/munge.key is missing (reinstall munge)"
    munged --force --pid-file="$STATE/munged.pid" --log-file="$STATE/munged.log" \
        || fail "munged did not start (see $STATE/munged.log)"
fi

slurmctld -f "$CONF" || fail "slurmctld did not start (see $STATE/slurmctld.log)"
slurmd -f "$CONF" -N localhost || fail "slurmd did not start (see $STATE/slurmd.log)"

for _ in $(seq 1 $((WAIT_S * 2))); do
    if node_idle; then
        log "daemons up in $(elapsed "$t0") s (install included: $(elapsed "$t_start") s)"
        log "PIDs: munged $(cat "$STATE/munged.pid" 2>/dev/null || echo '(reused)')," \
            "slurmctld $(cat "$STATE/slurmctld.pid"), slurmd $(cat "$STATE/slurmd.pid")"
        report 1
        exit 0
    fi
    sleep 0.5
done
sinfo -N -l >&2 || true
tail -n 20 "$STATE/slurmctld.log" "$STATE/slurmd.log" >&2 || true
fail "node localhost not idle after $WAIT_S s"
