#!/usr/bin/env bash
# Start a single-node Slurm cluster on loopback for CI: munged, MariaDB, slurmdbd, slurmctld and
# slurmd, each in the foreground as a background child, its PID recorded in $STATE/run/ so that
# stop.sh stops exactly these processes. Installs the Debian packages first if they are missing.
# Reruns on the same machine work: a cluster left by an earlier run is stopped and its state wiped.
#
#   bash .ci/slurm/start.sh     (as root; the caller traps EXIT to run stop.sh)
#
# Facts for Slurm 22.05 from Debian 12 without systemd or cgroups are in slurm.conf.in. What the
# executor plugin needs: the config at /etc/slurm/slurm.conf (its job step drops SLURM_CONF),
# slurmdbd for sacct (its default status check), an account and a partition to submit to.
set -euo pipefail
HERE=$(cd "$(dirname "$0")" && pwd)
# shellcheck source=common.sh
source "$HERE/common.sh"

ACCOUNT=${HANDS3D_SLURM_ACCOUNT:-hands3d}
PACKAGES=(slurm-wlm slurmdbd munge mariadb-server)

if ((EUID != 0)); then
    log "must run as root (it writes /etc/slurm and starts system daemons)"
    exit 1
fi

missing=()
for package in "${PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}' "$package" 2>/dev/null | grep -q "install ok installed" || missing+=("$package")
done
if ((${#missing[@]})); then
    log "installing ${missing[*]}"
    apt_log=${TMPDIR:-/tmp}/hands3d-slurm-apt.log
    # The packages' scripts start no daemon on these machines (no init system, policy-rc.d says no);
    # one that did would be caught by the check below.
    { timeout 300 apt-get update -q &&
        DEBIAN_FRONTEND=noninteractive timeout 600 apt-get install -y -q --no-install-recommends \
            "${missing[@]}"; } >"$apt_log" 2>&1 || { tail -20 "$apt_log" >&2; exit 1; }
fi

# A cluster of an earlier run (for example one killed before its trap ran) is stopped first.
bash "$HERE/stop.sh"

for conf in /etc/slurm/slurm.conf /etc/slurm/slurmdbd.conf; do
    if [[ -s $conf ]] && [[ $(head -1 "$conf") != "$MARKER"* ]]; then
        log "$conf exists and was not written by this script; refusing to overwrite it"
        exit 1
    fi
done
for daemon in "${DAEMONS[@]}"; do
    # Detection only: a daemon of the same name that is not ours would take our ports or sockets.
    if pid=$(pgrep -x -r D,R,S,T,t "$daemon"); then
        log "a $daemon that this script did not start is running (PID $pid); stop it first"
        exit 1
    fi
done

rm -rf "$STATE"
mkdir -p "$RUN_DIR" "$LOG_DIR" "$STATE/slurmctld" "$STATE/slurmd"

# start_daemon NAME COMMAND...: run COMMAND (which must stay in the foreground) in the background.
start_daemon() {
    local name=$1
    shift
    "$@" </dev/null >>"$LOG_DIR/$name.out" 2>&1 &
    echo $! >"$RUN_DIR/$name.pid"
    log "started $name (PID $!)"
}

# show_logs: the end of every daemon log, for a failed start.
show_logs() {
    local file
    for file in "$LOG_DIR"/*; do
        echo "---- $file" >&2
        tail -15 "$file" >&2
    done
}
# On failure: show why, and stop what was started (the caller's trap may run stop.sh again: harmless).
trap 'status=$?; if ((status)); then show_logs; bash "$HERE/stop.sh"; fi; exit $status' EXIT

# munge: authentication for every Slurm daemon and command.
install -d -o munge -g munge -m 0755 /run/munge
[[ -s /etc/munge/munge.key ]] || mungekey --create --keyfile /etc/munge/munge.key
chown munge:munge /etc/munge/munge.key
chmod 0400 /etc/munge/munge.key
start_daemon munged setpriv --reuid=munge --regid=munge --init-groups /usr/sbin/munged --foreground
wait_up munged 30 bash -c 'munge -n | unmunge'

# MariaDB for slurmdbd: a fresh data directory under $STATE, Unix socket only.
install -d -o mysql -g mysql -m 0755 /run/mysqld
install -d -o mysql -g mysql "$STATE/mysql"
timeout 120 mariadb-install-db --no-defaults --user=mysql --datadir="$STATE/mysql" \
    --auth-root-authentication-method=socket --skip-test-db >"$LOG_DIR/mariadb-install-db.out" 2>&1
start_daemon mariadbd /usr/sbin/mariadbd --no-defaults --user=mysql --datadir="$STATE/mysql" \
    --socket=/run/mysqld/mysqld.sock --pid-file=/run/mysqld/hands3d-ci.pid --skip-networking \
    --innodb-buffer-pool-size=64M --log-error="$LOG_DIR/mariadb.log"
wait_up mariadbd 60 mariadb-admin --no-defaults --socket=/run/mysqld/mysqld.sock ping

# Configuration: the number of CPUs and most of the memory of this machine.
cpus=$(nproc)
mem_mb=$(awk '/^MemTotal:/ {printf "%d", $2 / 1024 * 0.8}' /proc/meminfo)
mkdir -p /etc/slurm
sed -e "s|@STATE@|$STATE|g" -e "s|@CPUS@|$cpus|g" -e "s|@MEM_MB@|$mem_mb|g" \
    "$HERE/slurm.conf.in" >/etc/slurm/slurm.conf
chmod 0644 /etc/slurm/slurm.conf
install -m 0600 /dev/null /etc/slurm/slurmdbd.conf
sed -e "s|@STATE@|$STATE|g" "$HERE/slurmdbd.conf.in" >/etc/slurm/slurmdbd.conf

start_daemon slurmdbd /usr/sbin/slurmdbd -D
wait_up slurmdbd 60 sacctmgr -n list cluster

# The cluster, an account to submit with (the plugin validates it with sacctmgr) and root in it.
timeout 30 sacctmgr -i add cluster hands3d >/dev/null
timeout 30 sacctmgr -i add account "$ACCOUNT" Description="hands3d CI" Organization=hands3d >/dev/null
timeout 30 sacctmgr -i add user root Account="$ACCOUNT" DefaultAccount="$ACCOUNT" >/dev/null

start_daemon slurmctld /usr/sbin/slurmctld -D -i -f /etc/slurm/slurm.conf
wait_up slurmctld 60 bash -c 'scontrol ping | grep -q UP'
start_daemon slurmd /usr/sbin/slurmd -D -N localhost -f /etc/slurm/slurm.conf
wait_up slurmd 60 bash -c '[[ $(sinfo -h -n localhost -o %T) == idle ]]'

# Smoke test: one job through the scheduler and the accounting database.
timeout 60 srun -A "$ACCOUNT" -t 1 -n 1 true
wait_for "sacct to list the smoke-test job" 30 bash -c '[[ -n $(sacct -n -X -o JobID) ]]'
log "Slurm is up: $(sinfo -h -o '%P %D %c %m %T'), state in $STATE"
