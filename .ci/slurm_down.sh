#!/usr/bin/env bash
# Stop the daemons .ci/slurm_up.sh started, by the PIDs in its state directory.
#
# Only processes whose PID file is in the state dir and whose command name matches are
# signalled (TERM, then KILL after 10 s); a munged that slurm_up.sh reused is left alone.
# Then the slurm.conf that slurm_up.sh wrote is removed: with a config but no slurmctld,
# every SLURM client call (and so every `snakemake` start, whose slurm executor plugin runs
# `scontrol show config` when imported) waits ~10 s for a timeout.
# Usage: .ci/slurm_down.sh          (state dir: $SPECTROPOL_SLURM_DIR or /tmp/spectropol-slurm)
set -euo pipefail

STATE="${SPECTROPOL_SLURM_DIR:-/tmp/spectropol-slurm}"
CONF="${SPECTROPOL_SLURM_CONF:-/etc/slurm/slurm.conf}"
MARK="# Written by .ci/slurm_up.sh"

stop() {  # stop <name>: the daemon named <name> whose PID is in $STATE/<name>.pid
    local name=$1 pidfile="$STATE/$1.pid" pid
    [[ -f "$pidfile" ]] || return 0
    pid=$(cat "$pidfile")
    if [[ "$pid" =~ ^[0-9]+$ ]] && [[ "$(cat "/proc/$pid/comm" 2>/dev/null)" == "$name" ]]; then
        kill -TERM "$pid" 2>/dev/null || true
        for _ in $(seq 1 20); do
            kill -0 "$pid" 2>/dev/null || break
            sleep 0.5
        done
        if kill -0 "$pid" 2>/dev/null; then kill -KILL "$pid" 2>/dev/null || true; fi
        echo "slurm_down: stopped $name ($pid)" >&2
    fi
    rm -f "$pidfile"
}

stop slurmd
stop slurmctld
stop munged
if [[ -f "$CONF" ]] && grep -qxF "$MARK" "$CONF"; then rm -f "$CONF"; fi
