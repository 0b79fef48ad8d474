#!/usr/bin/env bash
# A one-node Slurm on this machine, for tests/slurm.rs (issue 29): munged,
# slurmctld and slurmd on 127.0.0.1 under a directory of their own, as root.
#
#   scripts/slurm-local.sh start DIR   # writes DIR/slurm.conf; then SLURM_CONF=DIR/slurm.conf sbatch …
#   scripts/slurm-local.sh stop DIR
#
# Needs Debian's slurmctld, slurmd, slurm-client and munge (.ci/run installs
# them). Fails saying why if a daemon does not come up (its log is printed).
set -euo pipefail
cmd=${1:?start or stop}
dir=$(realpath -m "${2:?a directory}")
host=$(hostname -s)

stop() {
  for p in slurmd slurmctld munged; do
    f="$dir/$p.pid"
    if [ -f "$f" ]; then
      kill "$(cat "$f")" 2>/dev/null || true
    fi
  done
  sleep 0.5
  for p in slurmd slurmctld munged; do
    f="$dir/$p.pid"
    if [ -f "$f" ]; then
      kill -9 "$(cat "$f")" 2>/dev/null || true
      rm -f "$f"
    fi
  done
}

fail() {
  echo "slurm-local: $1" >&2
  for l in "$dir"/log/*.log; do
    [ -f "$l" ] && { echo "--- $l" >&2; tail -20 "$l" >&2; }
  done
  stop
  exit 1
}

case "$cmd" in
start)
  for b in munged slurmctld slurmd sbatch squeue; do
    command -v "$b" >/dev/null 2>&1 || fail "$b is not installed (apt-get install slurmctld slurmd slurm-client munge)"
  done
  mkdir -p "$dir"/{spool,state,log,munge}
  chmod 700 "$dir/munge"
  key=/etc/munge/munge.key
  if [ ! -f "$key" ]; then
    key="$dir/munge/munge.key"
    dd if=/dev/urandom of="$key" bs=1 count=1024 status=none
    chmod 400 "$key"
  fi
  # Ports of its own (not 6817/6818), so a Slurm already on the machine is untouched.
  base=$((20000 + ($$ % 20000)))
  cat > "$dir/slurm.conf" <<CONF
ClusterName=teleop-local
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$base
SlurmdPort=$((base + 1))
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$dir/munge/munge.socket
CredType=cred/munge
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SchedulerType=sched/builtin
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
MpiDefault=none
SlurmctldTimeout=30
SlurmdTimeout=30
MinJobAge=300
NodeName=$host NodeAddr=127.0.0.1 CPUs=$(nproc) State=UNKNOWN
PartitionName=local Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
  munged --force --socket="$dir/munge/munge.socket" --key-file="$key" --pid-file="$dir/munged.pid" \
    --log-file="$dir/log/munged.log" --seed-file="$dir/munge/seed" || fail "munged did not start"
  export SLURM_CONF="$dir/slurm.conf"
  slurmctld -i || fail "slurmctld did not start"
  slurmd || fail "slurmd did not start"
  for _ in $(seq 1 100); do
    if sinfo -h -o '%t' 2>/dev/null | grep -qE '^(idle|mix|alloc)'; then
      echo "$dir/slurm.conf"
      exit 0
    fi
    sleep 0.2
  done
  fail "the node never became idle (sinfo: $(sinfo -h 2>&1 | head -3))"
  ;;
stop)
  stop
  ;;
*)
  echo "usage: $0 start|stop DIR" >&2
  exit 2
  ;;
esac
