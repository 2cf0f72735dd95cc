#!/usr/bin/env bash
# A real single-node Slurm cluster in a scratch folder, for tests and for
# trying `ppm-drive slurm` on one machine (Debian 12's slurm-wlm 22.05 and
# munge, installed by scripts/install-deps.sh; root, no systemd needed).
#
#   scripts/slurm-test-cluster.sh start DIR   # prints the SLURM_CONF to export
#   scripts/slurm-test-cluster.sh stop DIR
#
# start: a private munge (its own random key and socket in DIR), a generated
# DIR/slurm.conf (found through SLURM_CONF; nothing in /etc is touched),
# slurmctld and slurmd started in the foreground under setsid and
# backgrounded, their PIDs in DIR/*.pid; waits until the node is idle and
# can run a job. If any step fails, what was started is stopped (trap).
# stop: cancels every job, waits for the job steps' sockets in the spool
# folder to vanish (slurmstepd outlives slurmd), then stops the daemons by
# their recorded PIDs, never by name. Ports 6817 and 6818 must be free.
set -euo pipefail

cmd="${1:-}"
dir="${2:-}"
if [ -z "$cmd" ] || [ -z "$dir" ]; then
    echo "usage: $0 start|stop DIR" >&2
    exit 2
fi
mkdir -p "$dir"
dir="$(cd "$dir" && pwd)"
conf="$dir/slurm.conf"
export SLURM_CONF="$conf"

# Waits up to $1 seconds for the command "${@:2}" to succeed.
wait_for() {
    local deadline=$((SECONDS + $1))
    shift
    until "$@" >/dev/null 2>&1; do
        if [ "$SECONDS" -ge "$deadline" ]; then
            return 1
        fi
        sleep 0.2
    done
}

alive() { [ -n "${1:-}" ] && kill -0 "$1" 2>/dev/null; }

# Stops the process whose PID is in $1 (TERM, then KILL after 20 s).
stop_pid() {
    local file="$1" pid
    [ -f "$file" ] || return 0
    pid="$(cat "$file")"
    if alive "$pid"; then
        kill -TERM "$pid" 2>/dev/null || true
        local t=0
        while alive "$pid" && [ "$t" -lt 100 ]; do
            sleep 0.2
            t=$((t + 1))
        done
        if alive "$pid"; then
            kill -KILL "$pid" 2>/dev/null || true
        fi
    fi
    rm -f "$file"
}

# Step sockets: spool/NODENAME_JOBID.STEPID
no_steps() { ! compgen -G "$dir/spool/localhost_*" >/dev/null; }

stop_cluster() {
    if [ -f "$dir/slurmctld.pid" ] && alive "$(cat "$dir/slurmctld.pid")"; then
        scancel --full --quiet --user="$(id -un)" >/dev/null 2>&1 || true
        if ! wait_for 120 no_steps; then
            echo "slurm-test-cluster: job steps still running after 120 s: $(ls "$dir/spool")" >&2
        fi
    fi
    stop_pid "$dir/slurmd.pid"
    stop_pid "$dir/slurmctld.pid"
    stop_pid "$dir/munged.pid"
}

write_conf() {
    local cpus mem
    cpus="$(nproc)"
    mem="$(slurmd -C 2>/dev/null | sed -n 's/.*RealMemory=\([0-9]*\).*/\1/p' | head -n1)"
    mem="${mem:-1000}"
    cat >"$conf" <<EOF
ClusterName=ci
SlurmctldHost=localhost
SlurmUser=root
SlurmdUser=root
SlurmctldPort=6817
SlurmdPort=6818
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$dir/munge.sock
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/filetxt
JobCompLoc=$dir/jobcomp.txt
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerParameters=batch_sched_delay=0
MailProg=/bin/true
MinJobAge=600
ReturnToService=2
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pidfile
SlurmdPidFile=$dir/slurmd.pidfile
SlurmctldLogFile=$dir/slurmctld.log
SlurmdLogFile=$dir/slurmd.log
NodeName=localhost NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOF
}

node_idle() { sinfo -h -N -o '%t' 2>/dev/null | grep -qx 'idle'; }

start_cluster() {
    for p in sbatch slurmctld slurmd munged; do
        command -v "$p" >/dev/null 2>&1 || {
            echo "slurm-test-cluster: '$p' is not installed (apt-get install slurmctld slurmd slurm-client munge, or run scripts/install-deps.sh)" >&2
            exit 2
        }
    done
    if [ -f "$dir/slurmctld.pid" ] && alive "$(cat "$dir/slurmctld.pid")"; then
        echo "slurm-test-cluster: already running in $dir (stop it first)" >&2
        exit 2
    fi
    trap 'echo "slurm-test-cluster: start failed; stopping what was started" >&2; stop_cluster' ERR
    rm -rf "$dir/state" "$dir/spool"
    mkdir -p "$dir/state" "$dir/spool"
    (umask 077 && head -c 1024 /dev/urandom >"$dir/munge.key")
    setsid munged -F --force --socket="$dir/munge.sock" --key-file="$dir/munge.key" \
        --pid-file="$dir/munged.pidfile" --log-file="$dir/munged.log" \
        --seed-file="$dir/munged.seed" </dev/null >>"$dir/munged.out" 2>&1 &
    echo $! >"$dir/munged.pid"
    wait_for 20 test -S "$dir/munge.sock"
    write_conf
    setsid slurmctld -D -i -f "$conf" </dev/null >>"$dir/slurmctld.out" 2>&1 &
    echo $! >"$dir/slurmctld.pid"
    setsid slurmd -D -N localhost -f "$conf" </dev/null >>"$dir/slurmd.out" 2>&1 &
    echo $! >"$dir/slurmd.pid"
    if ! wait_for 120 node_idle; then
        echo "slurm-test-cluster: the node did not become idle in 120 s; see $dir/slurmctld.log" >&2
        false
    fi
    # slurmctld schedules nothing right after it starts: run one job to be sure.
    if ! wait_for 120 srun --quiet -N1 -n1 -t 1 true; then
        echo "slurm-test-cluster: a test job did not run in 120 s; see $dir/slurmd.log" >&2
        false
    fi
    trap - ERR
    echo "export SLURM_CONF=$conf"
}

case "$cmd" in
    start) start_cluster ;;
    stop) stop_cluster ;;
    *)
        echo "usage: $0 start|stop DIR" >&2
        exit 2
        ;;
esac
