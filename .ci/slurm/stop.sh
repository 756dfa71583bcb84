#!/usr/bin/env bash
# Stop the CI Slurm cluster that start.sh started: its jobs first, then slurmd, slurmctld,
# slurmdbd, MariaDB and munged, each by the PID that start.sh recorded (SIGTERM, then SIGKILL after
# a grace period). Never kills anything by name. Safe to run when nothing is running, and twice.
#
#   bash .ci/slurm/stop.sh
set -uo pipefail
HERE=$(cd "$(dirname "$0")" && pwd)
# shellcheck source=common.sh
source "$HERE/common.sh"

[[ -d $RUN_DIR ]] || exit 0

# Jobs of this cluster (only ours run on it): cancel them while slurmctld and slurmd still run, so
# that no slurmstepd or job process is left behind.
if [[ -n $(pid_of slurmctld) ]]; then
    jobs=$(timeout 10 squeue -h -o %i 2>/dev/null | tr '\n' ' ')
    if [[ -n ${jobs// /} ]]; then
        log "cancelling jobs $jobs"
        # shellcheck disable=SC2086
        timeout 10 scancel $jobs 2>/dev/null
        wait_for "cancelled jobs to end" 30 bash -c '[[ -z $(squeue -h -t R,CG -o %i) ]]' ||
            log "jobs still ending: $(timeout 5 squeue -h 2>/dev/null)"
    fi
fi

status=0
for ((i = ${#DAEMONS[@]} - 1; i >= 0; i--)); do
    name=${DAEMONS[i]}
    pid=$(pid_of "$name")
    if [[ -z $pid ]]; then
        rm -f "$RUN_DIR/$name.pid"
        continue
    fi
    kill -TERM "$pid" 2>/dev/null
    for _ in $(seq 60); do                      # up to 30 s for a clean shutdown
        alive "$pid" || break
        sleep 0.5
    done
    if alive "$pid"; then
        log "$name (PID $pid) did not stop after SIGTERM; sending SIGKILL"
        kill -KILL "$pid" 2>/dev/null
        for _ in $(seq 20); do
            alive "$pid" || break
            sleep 0.5
        done
    fi
    if alive "$pid"; then
        log "could not stop $name (PID $pid)"
        status=1
    else
        log "stopped $name (PID $pid)"
        rm -f "$RUN_DIR/$name.pid"
    fi
done
exit $status
