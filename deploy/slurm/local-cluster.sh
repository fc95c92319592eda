#!/usr/bin/env bash
# A single-node Slurm cluster on this machine, for trying deploy/slurm and for the opt-in
# test (tests/it/slurm.rs). As root, with Debian's slurmctld, slurmd, slurm-client and munge
# installed (`install` does that).
#
#   deploy/slurm/local-cluster.sh install   # apt-get the packages (once)
#   deploy/slurm/local-cluster.sh start     # munged, slurmctld, slurmd; waits for the node
#   deploy/slurm/local-cluster.sh stop      # stops the three daemons it started
#
# It writes /etc/munge/munge.key (if missing) and /etc/slurm/slurm.conf (replacing it), and
# keeps its state and pid files in RELIGHT_SLURM_STATE (default /tmp/relight-slurm).
set -euo pipefail
state="${RELIGHT_SLURM_STATE:-/tmp/relight-slurm}"

install() {
  if command -v slurmctld >/dev/null && command -v slurmd >/dev/null && command -v sbatch >/dev/null \
    && command -v munged >/dev/null; then
    return
  fi
  export DEBIAN_FRONTEND=noninteractive
  apt-get update
  apt-get install -y slurmctld slurmd slurm-client munge
}

start() {
  host="$(hostname -s)"
  mkdir -p "$state/ctld" "$state/d" /etc/slurm /etc/munge /run/munge /var/log/munge /var/lib/munge
  if [[ ! -s /etc/munge/munge.key ]]; then
    head -c 1024 /dev/urandom >/etc/munge/munge.key
  fi
  chown munge:munge /etc/munge/munge.key /run/munge /var/log/munge /var/lib/munge /etc/munge
  chmod 400 /etc/munge/munge.key
  cat >/etc/slurm/slurm.conf <<CONF
ClusterName=relight
SlurmctldHost=$host
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SlurmUser=root
ReturnToService=2
StateSaveLocation=$state/ctld
SlurmdSpoolDir=$state/d
SlurmctldPidFile=$state/slurmctld.pid
SlurmdPidFile=$state/slurmd.pid
SlurmctldLogFile=$state/slurmctld.log
SlurmdLogFile=$state/slurmd.log
NodeName=$host CPUs=$(nproc) RealMemory=4000 State=UNKNOWN
PartitionName=main Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
  su -s /bin/sh munge -c "munged --pid-file=/run/munge/munged.pid" || true
  cp /run/munge/munged.pid "$state/munged.pid" 2>/dev/null || true
  slurmctld
  slurmd
  for _ in $(seq 1 60); do
    if sinfo -h -o %t 2>/dev/null | grep -Eq '^(idle|mix|alloc)'; then
      echo "local-cluster: node $host is up ($(sinfo -h -o '%P %t %c CPUs'))"
      return
    fi
    sleep 0.5
  done
  echo "local-cluster: the node did not come up; see $state/*.log" >&2
  exit 1
}

stop() {
  for daemon in slurmd slurmctld munged; do
    pid_file="$state/$daemon.pid"
    if [[ -s "$pid_file" ]]; then
      kill "$(cat "$pid_file")" 2>/dev/null || true
      rm -f "$pid_file"
    fi
  done
}

case "${1:-}" in
  install) install ;;
  start) start ;;
  stop) stop ;;
  *) echo "usage: $0 install|start|stop" >&2; exit 2 ;;
esac
