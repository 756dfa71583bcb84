# Shared by start.sh and stop.sh (sourced, not run): where the CI cluster keeps its state,
# which daemons it runs, and how to wait for something without ever hanging.

STATE=${HANDS3D_SLURM_STATE:-/tmp/hands3d-slurm}
RUN_DIR=$STATE/run   # <daemon>.pid: the PID start.sh started (the daemon itself, run in the foreground)
LOG_DIR=$STATE/log
MARKER="# hands3d-ci"
# Start order; stop.sh stops them in reverse.
DAEMONS=(munged mariadbd slurmdbd slurmctld slurmd)

log() { echo "[slurm-ci $(date +%H:%M:%S)] $*" >&2; }

# wait_for DESCRIPTION SECONDS COMMAND...: retry COMMAND every half second until it succeeds;
# after SECONDS, fail with the description (the caller's trap then stops what was started).
wait_for() {
    local what=$1 seconds=$2
    shift 2
    local deadline=$((SECONDS + seconds))
    until timeout 10 "$@" >/dev/null 2>&1; do
        if ((SECONDS >= deadline)); then
            log "timed out after ${seconds}s waiting for $what"
            return 1
        fi
        sleep 0.5
    done
}

# wait_up NAME SECONDS COMMAND...: like wait_for, for daemon NAME; fails at once if it died.
wait_up() {
    local name=$1 seconds=$2
    shift 2
    local deadline=$((SECONDS + seconds))
    until timeout 10 "$@" >/dev/null 2>&1; do
        if [[ -z $(pid_of "$name") ]]; then
            log "$name exited during startup (see $LOG_DIR)"
            return 1
        fi
        if ((SECONDS >= deadline)); then
            log "timed out after ${seconds}s waiting for $name"
            return 1
        fi
        sleep 0.5
    done
}

# alive PID: the process exists and is not a zombie (an exiting daemon may still hold its sockets).
alive() {
    local state
    state=$(awk '{print $3}' "/proc/$1/stat" 2>/dev/null) || return 1
    [[ -n $state && $state != Z && $state != X ]]
}

# pid_of NAME: the recorded PID of daemon NAME if that process still runs that program, else nothing.
pid_of() {
    local file=$RUN_DIR/$1.pid pid
    [[ -f $file ]] || return 0
    pid=$(<"$file")
    [[ $pid =~ ^[0-9]+$ ]] || return 0
    alive "$pid" || return 0
    # Guard against PID reuse: the process must still be the daemon we started (an exiting
    # process has an empty command line).
    local cmdline
    cmdline=$(tr '\0' ' ' <"/proc/$pid/cmdline" 2>/dev/null) || return 0
    if [[ -z $cmdline || $cmdline == *"$1"* ]]; then
        echo "$pid"
    fi
}
