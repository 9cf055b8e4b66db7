#!/usr/bin/env bash
# A real one-node Slurm cluster on this machine, for the `slurm` tests (recipe:
# ../shared/slurm.md): a controller (slurmctld) and a compute daemon (slurmd) for this host,
# authenticated by munge. Must run as root.
#
#   scripts/slurm_cluster.sh start    installs slurm-wlm and munge if missing, starts what is
#                                     not running, waits until the node is idle; prints
#                                     `SLURM_CONF=...` (give it to demd and to sbatch & co.)
#   scripts/slurm_cluster.sh stop     stops the daemons this script started
#   scripts/slurm_cluster.sh status   sinfo and squeue; exit status 0 if the cluster runs
#   scripts/slurm_cluster.sh start-if-root   start as root, else say why not and exit 0 (the
#                                     ctest fixture: the tests then skip themselves)
#
# Idempotent: `start` twice starts nothing the second time, `stop` on a stopped cluster does
# nothing. The configuration and state live in $DEM_SLURM_DIR (default /tmp/dem-slurm), and the
# clients find it through SLURM_CONF: /etc/slurm is never touched, so this is harmless on a
# machine that has a Slurm configuration of its own (as long as ports 6817 and 6818 are free).
# The controller starts clean (-c): no jobs of an earlier cluster come back.
set -euo pipefail

dir="${DEM_SLURM_DIR:-/tmp/dem-slurm}"
conf="$dir/slurm.conf"
export SLURM_CONF="$conf"

die() { echo "slurm_cluster: $*" >&2; exit 1; }
alive() { [ -f "$1" ] && kill -0 "$(cat "$1")" 2>/dev/null; }

stop_pidfile() {  # pidfile name: TERM, wait up to 10 s, then KILL
  local pidfile="$1" name="$2" pid
  alive "$pidfile" || { rm -f "$pidfile"; return 0; }
  pid=$(cat "$pidfile")
  kill -TERM "$pid" 2>/dev/null || true
  for _ in $(seq 100); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
  if kill -0 "$pid" 2>/dev/null; then
    echo "slurm_cluster: $name ($pid) did not stop on TERM; KILL" >&2
    kill -KILL "$pid" 2>/dev/null || true
  fi
  rm -f "$pidfile"
}

start() {
  [ "$(id -u)" -eq 0 ] || die "must run as root (slurmd, slurmctld and munged are started here)"
  if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    echo "slurm_cluster: installing slurm-wlm munge"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -q >/dev/null
    apt-get install -y -q slurm-wlm munge >/dev/null
  fi
  local host cpus mem
  host=$(hostname)
  cpus=$(nproc)
  # What slurmd detects, so that the node is never refused for "low RealMemory".
  mem=$(slurmd -C 2>/dev/null | sed -n 's/.*RealMemory=\([0-9]*\).*/\1/p' | head -1)
  [ -n "$mem" ] || mem=1000
  mkdir -p "$dir/ctld" "$dir/d" "$dir/log" /run/munge
  cat > "$conf.new" <<CONF
# Written by scripts/slurm_cluster.sh: a one-node test cluster.
ClusterName=demtest
SlurmctldHost=$host
SlurmUser=root
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SwitchType=switch/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
JobCompType=jobcomp/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
StateSaveLocation=$dir/ctld
SlurmdSpoolDir=$dir/d
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
# Quick turnarounds for tests: a finished job stays known for 5 min, a killed step gets 5 s,
# a requeued job may start again after 10 s (cred_expire; Slurm's default is 120 s).
MinJobAge=300
KillWait=5
AuthInfo=cred_expire=10
SchedulerParameters=sched_interval=2
NodeName=$host CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=main Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
  mv "$conf.new" "$conf"

  if [ ! -f /etc/munge/munge.key ]; then
    dd if=/dev/urandom bs=1 count=1024 of=/etc/munge/munge.key 2>/dev/null
    chown munge:munge /etc/munge/munge.key
    chmod 400 /etc/munge/munge.key
  fi
  chown munge:munge /run/munge
  if ! munge -n >/dev/null 2>&1; then
    su -s /bin/sh munge -c /usr/sbin/munged
    touch "$dir/munged.ours"
    for _ in $(seq 50); do munge -n >/dev/null 2>&1 && break; sleep 0.1; done
    munge -n >/dev/null 2>&1 || die "munged does not answer"
  fi
  alive "$dir/slurmctld.pid" || slurmctld -c -f "$conf"
  alive "$dir/slurmd.pid" || slurmd -f "$conf"
  # Wait for the node to register and be idle (or busy with jobs of ours: mixed, allocated).
  local state=""
  for _ in $(seq 60); do
    state=$(sinfo -h -n "$host" -o %T 2>/dev/null | head -1 || true)
    case "$state" in idle|mixed|allocated|completing) break ;; esac
    sleep 0.5
  done
  case "$state" in
    idle|mixed|allocated|completing) ;;
    *) tail -n 20 "$dir/log/slurmctld.log" "$dir/log/slurmd.log" >&2 || true
       die "node $host is '${state:-unknown}', not idle (logs above)" ;;
  esac
  echo "SLURM_CONF=$conf"
}

stop() {
  # Jobs first, so that no worker outlives the cluster.
  if alive "$dir/slurmctld.pid"; then
    scancel --full --quiet --partition=main 2>/dev/null || true
    sleep 1
  fi
  stop_pidfile "$dir/slurmd.pid" slurmd
  stop_pidfile "$dir/slurmctld.pid" slurmctld
  if [ -f "$dir/munged.ours" ]; then
    stop_pidfile /run/munge/munged.pid munged
    rm -f "$dir/munged.ours"
  fi
}

case "${1:-}" in
  start) start ;;
  stop) stop ;;
  start-if-root)
    if [ "$(id -u)" -ne 0 ]; then
      echo "slurm_cluster: not root: no test cluster; the slurm tests will be skipped"
    else
      start
    fi ;;
  status)
    alive "$dir/slurmctld.pid" && alive "$dir/slurmd.pid" || { echo "not running"; exit 1; }
    sinfo; squeue ;;
  *) echo "usage: $0 start|stop|status" >&2; exit 64 ;;
esac
