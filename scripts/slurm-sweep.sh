#!/usr/bin/env bash
# The sharded main-suite sweep on a real scheduler: a single-node Slurm (Debian's slurm-wlm and
# munge) brought up on this machine, the suite submitted as one `sbatch --array` job of
# SHARDS tasks (`cisense eval --shard k/N`), the shards merged with `cisense merge`, and the
# merged files compared byte for byte with an unsharded run of the same suite.
#
#   sudo scripts/slurm-sweep.sh                     # CI's small suite: 2 scenarios, 50 steps, 3 shards
#   SCENARIOS=250 STEPS=500 SHARDS=16 sudo scripts/slurm-sweep.sh   # the full main suite
#
# As root on Debian (bookworm or later): installs slurm-wlm and munge when missing, writes a
# one-node slurm.conf under /etc/slurm (only when none exists, or when it is the one this script
# wrote), starts munged, slurmctld and slurmd, and stops the daemons it started when done.
# On a real cluster none of the bring-up applies; see README "Big sweeps on a cluster".
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT="$PWD"

SCENARIOS="${SCENARIOS:-2}"
STEPS="${STEPS:-50}"
SHARDS="${SHARDS:-3}"
METHODS="${METHODS:-fc,ws,mcpp,pm,marl,marl-raw}"
WORK="${SLURM_SWEEP_DIR:-$ROOT/target/slurm-sweep}"
CISENSE="$ROOT/target/release/cisense"
MARK="# written by cisense scripts/slurm-sweep.sh"

step() { printf '\n==> %s\n' "$*"; }

if [ "$(id -u)" -ne 0 ]; then
  echo "slurm-sweep: run as root (it installs and starts slurm-wlm and munge)" >&2
  exit 2
fi

step "Debian packages: slurm-wlm, munge"
if ! command -v slurmctld >/dev/null 2>&1 || ! command -v munged >/dev/null 2>&1; then
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends slurm-wlm munge >/dev/null
fi
slurmctld -V

step "cisense (release)"
# `--workspace`, not `-p cisense-sim-host`: the trainer's dependencies (burn) turn on features
# of shared crates (num-traits, bytemuck, half), so a build of sim-host alone resolves other
# features and builds a second variant of sim-host (and of those crates, where cargo has not
# built them before) beside the one `cargo test --workspace --release` has just built.
cargo build --release --workspace --bin cisense
[ -x "$CISENSE" ]

# ---- a one-node cluster ----------------------------------------------------------------------
NODE="$(hostname -s)"
CPUS="$(nproc)"
MEM_MB="$(awk '/MemTotal/ {print int($2 / 1024 * 0.9)}' /proc/meminfo)"
CONF=/etc/slurm/slurm.conf
mkdir -p /etc/slurm /var/spool/slurmctld /var/spool/slurmd /var/log/slurm /run/munge
if [ -f "$CONF" ] && ! grep -qF "$MARK" "$CONF"; then
  echo "slurm-sweep: $CONF exists and is not this script's; refusing to touch a real cluster's configuration" >&2
  exit 2
fi
grep -q "[[:space:]]$NODE\$\|[[:space:]]$NODE[[:space:]]" /etc/hosts || echo "127.0.0.1 $NODE" >>/etc/hosts
cat >"$CONF" <<EOF
$MARK
ClusterName=cisense
SlurmctldHost=$NODE
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=/var/spool/slurmctld
SlurmdSpoolDir=/var/spool/slurmd
SlurmctldPidFile=/run/slurmctld.pid
SlurmdPidFile=/run/slurmd.pid
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
# No cgroups: containers and CI boxes often have none to give.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
ReturnToService=2
MpiDefault=none
NodeName=$NODE CPUs=$CPUS RealMemory=$MEM_MB State=UNKNOWN
PartitionName=main Nodes=$NODE Default=YES MaxTime=INFINITE State=UP
EOF

STARTED=()
cleanup() {
  local pids=()
  for d in "${STARTED[@]}"; do
    if [ -f "/run/$d.pid" ]; then pids+=("$(cat "/run/$d.pid")"); fi
  done
  [ "${#pids[@]}" -eq 0 ] && return 0
  kill "${pids[@]}" 2>/dev/null || true
  for _ in $(seq 50); do
    local alive=0
    for p in "${pids[@]}"; do kill -0 "$p" 2>/dev/null && alive=1; done
    [ "$alive" -eq 0 ] && break
    sleep 0.2
  done
}
trap cleanup EXIT

step "munge"
if [ ! -s /etc/munge/munge.key ]; then
  (command -v mungekey >/dev/null && mungekey --create --force) ||
    dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 status=none
fi
chown munge:munge /etc/munge/munge.key /run/munge 2>/dev/null || true
chmod 0400 /etc/munge/munge.key
if ! munge -n >/dev/null 2>&1; then
  runuser -u munge -- munged --pid-file=/run/munge/munged.pid 2>/dev/null ||
    munged --force --pid-file=/run/munge/munged.pid
  ln -sf /run/munge/munged.pid /run/munged.pid
  STARTED+=(munged)
fi
munge -n | unmunge >/dev/null

step "slurmctld + slurmd on $NODE ($CPUS CPUs, $MEM_MB MB)"
if ! scontrol ping >/dev/null 2>&1; then
  slurmctld -i
  STARTED+=(slurmctld)
fi
if ! pgrep -x slurmd >/dev/null 2>&1; then
  slurmd
  STARTED+=(slurmd)
fi
for _ in $(seq 60); do
  sinfo -h -N -o '%T' 2>/dev/null | grep -qE '^(idle|mixed|allocated)' && break
  sleep 1
done
sinfo -N
scontrol update NodeName="$NODE" State=RESUME >/dev/null 2>&1 || true

# ---- the sweep -------------------------------------------------------------------------------
SUITE=(--suite main --methods "$METHODS" --robots 3,4,5 --scenarios "$SCENARIOS" --steps "$STEPS")
rm -rf "$WORK"
mkdir -p "$WORK/shards" "$WORK/logs"
cat >"$WORK/eval.sbatch" <<EOF
#!/bin/bash
#SBATCH --job-name=cisense-main
#SBATCH --array=1-$SHARDS
#SBATCH --cpus-per-task=1
#SBATCH --output=$WORK/logs/%a.log
# One shard of the main suite per array task; the task's index is all it needs.
cd "$ROOT"
exec "$CISENSE" eval ${SUITE[*]} --threads 1 --shard "\${SLURM_ARRAY_TASK_ID}/$SHARDS" --out "$WORK/shards/\${SLURM_ARRAY_TASK_ID}"
EOF
# --methods holds commas only, so the unquoted expansion above is one word per argument.

step "sbatch --array=1-$SHARDS (${SCENARIOS} scenarios × 3 team sizes × methods $METHODS, $STEPS steps)"
t0=$(date +%s)
if ! sbatch --wait --parsable "$WORK/eval.sbatch" >"$WORK/job_id"; then
  echo "slurm-sweep: the array job failed; task logs:" >&2
  tail -n 20 "$WORK"/logs/*.log >&2 || true
  exit 1
fi
echo "job $(cat "$WORK/job_id")"
JOB="$(cat "$WORK/job_id")"
t1=$(date +%s)
# (no accounting daemon: sbatch --wait's exit status is the array's, and each shard's
# manifest is its proof of completion)
for k in $(seq "$SHARDS"); do
  [ -f "$WORK/shards/$k/manifest.json" ] || { echo "shard $k has no manifest:"; cat "$WORK/logs/$k.log"; exit 1; }
  echo "  task $k: $(tail -n 1 "$WORK/logs/$k.log")"
done

step "cisense merge"
"$CISENSE" merge "$WORK"/shards/* --out "$WORK/merged" >/dev/null

step "unsharded run of the same suite"
t2=$(date +%s)
"$CISENSE" eval "${SUITE[@]}" --out "$WORK/unsharded" >/dev/null
t3=$(date +%s)

step "merged ≡ unsharded, byte for byte"
for f in episodes.csv summary.csv summary.md main_results.svg main_results.png; do
  cmp "$WORK/merged/$f" "$WORK/unsharded/$f"
  echo "  $f identical ($(wc -c <"$WORK/merged/$f") bytes, sha256 $(sha256sum "$WORK/merged/$f" | cut -c1-16)…)"
done
ROWS="$(($(wc -l <"$WORK/merged/episodes.csv") - 1))"
echo "slurm sweep: job $JOB, $SHARDS array tasks, $ROWS episodes: sharded $((t1 - t0)) s on Slurm, unsharded $((t3 - t2)) s; merged output identical"
