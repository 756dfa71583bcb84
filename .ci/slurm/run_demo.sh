#!/usr/bin/env bash
# CI check of Slurm execution: start a single-node Slurm on loopback, run the tiny demo once locally
# and once through Slurm with --workflow-profile profiles/slurm, check that both give the same
# results, and stop every daemon that start.sh started (trap on EXIT, also on failure).
#
#   bash .ci/slurm/run_demo.sh      (as root; PYTHON defaults to the clone's .venv/bin/python,
#                                    which needs the "cluster" extra: requirements/cluster.txt)
set -euo pipefail
REPO=$(cd "$(dirname "$0")/../.." && pwd)
HERE=$REPO/.ci/slurm
PYTHON=${PYTHON:-$REPO/.venv/bin/python}
# The CI cluster's account and partition (start.sh creates them); the profile reads these variables
# exactly as it does on a real cluster.
export HANDS3D_SLURM_ACCOUNT=hands3d HANDS3D_SLURM_PARTITION=hands3d

log() { echo "[slurm-ci $(date +%H:%M:%S)] $*" >&2; }

if ! "$PYTHON" -c "import snakemake_executor_plugin_slurm" 2>/dev/null; then
    log "$PYTHON lacks snakemake-executor-plugin-slurm: pip install --no-deps -r requirements/cluster.txt"
    exit 1
fi

WORK=$(mktemp -d "${TMPDIR:-/tmp}/hands3d-slurm-demo.XXXXXX")
child=
# run SECONDS LOGFILE COMMAND...: run COMMAND with a time limit, in the background and waited for,
# so that a signal to this script is handled at once (cleanup then stops COMMAND).
run() {
    local seconds=$1 logfile=$2
    shift 2
    timeout -k 30 "$seconds" "$@" >"$logfile" 2>&1 &
    child=$!
    wait "$child"
}
cleanup() {
    local status=$?
    if [[ -n $child ]] && kill -0 "$child" 2>/dev/null; then
        # timeout passes SIGTERM on to Snakemake, which cancels its Slurm jobs; SIGKILL 30 s later.
        kill -TERM "$child" 2>/dev/null
        for _ in $(seq 80); do kill -0 "$child" 2>/dev/null || break; sleep 0.5; done
    fi
    bash "$HERE/stop.sh" || status=1
    if ((status)); then
        # Keep the run for a look; show the end of each Slurm job log.
        log "FAILED; work dirs kept in $WORK"
        find "$WORK/slurm/.snakemake/slurm_logs" -name '*.log' 2>/dev/null | head -20 |
            while read -r f; do echo "---- $f" >&2; tail -20 "$f" >&2; done
    else
        rm -rf "$WORK"
    fi
    exit $status
}
trap cleanup EXIT
trap 'exit 143' TERM
trap 'exit 130' INT

t0=$SECONDS
bash "$HERE/start.sh"
t_setup=$((SECONDS - t0))
log "cluster setup took ${t_setup}s"

for name in local slurm; do
    "$PYTHON" "$HERE/tiny_demo.py" make "$WORK/$name"
done
snakemake=("$PYTHON" -m snakemake -s "$REPO/Snakefile")

t0=$SECONDS
run 900 "$WORK/local.log" "${snakemake[@]}" -d "$WORK/local" --configfile "$WORK/local/config.yaml" \
    --cores 2 || { tail -40 "$WORK/local.log"; exit 1; }
t_local=$((SECONDS - t0))
log "local run took ${t_local}s"

# CI-only settings on the command line, where they override the profile: the first status check
# 1 s after submission instead of 40 s (which costs ~40 s per DAG level), and keep the job logs.
t0=$SECONDS
run 1200 "$WORK/slurm.log" "${snakemake[@]}" -d "$WORK/slurm" --configfile "$WORK/slurm/config.yaml" \
    --workflow-profile "$REPO/profiles/slurm" \
    --slurm-init-seconds-before-status-checks 1 --slurm-keep-successful-logs ||
    { tail -60 "$WORK/slurm.log"; exit 1; }
t_slurm=$((SECONDS - t0))
jobs=$(timeout 30 sacct -n -X -o JobID,JobName%12,State | grep -c COMPLETED || true)
log "Slurm run took ${t_slurm}s ($jobs Slurm jobs completed, smoke test included)"
grep -q "Group job reconstruct\|group_reconstruct" "$WORK/slurm.log" ||
    { log "the Slurm run did not submit the reconstruct group as one job"; exit 1; }

"$PYTHON" "$HERE/tiny_demo.py" compare "$WORK/local" "$WORK/slurm"
log "setup ${t_setup}s, local run ${t_local}s, Slurm run ${t_slurm}s"
