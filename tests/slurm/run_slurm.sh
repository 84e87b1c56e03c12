#!/usr/bin/env bash
# run_slurm.sh SRC LAB WORK: a one-node Slurm cluster from Debian's packages (munged, slurmctld,
# slurmd in the foreground on this host, started and stopped here), the look-at benchmark's array
# job (scripts/slurm/bench-lookat.sbatch) submitted on a small plan in 4 shards, merged, and
# compared with the same plan run sequentially: the same results.json, timings aside.
set -euo pipefail
src=$1 lab=$2 work=$3
for p in munged slurmctld slurmd sbatch squeue; do
  command -v "$p" >/dev/null || { echo "FAIL: $p not found (scripts/setup.sh installs slurmctld, slurmd, slurm-client, munge)"; exit 1; }
done
rm -rf "$work" && mkdir -p "$work"/{munge,spool,state,log}
work=$(cd "$work" && pwd)
plan=(--quick --starts 4 --methods lb,ps)
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
  wait 2>/dev/null || true
}
trap cleanup EXIT

# munge: a key of our own and a socket in the work folder.
dd if=/dev/urandom of="$work/munge/munge.key" bs=1024 count=1 status=none
chmod 600 "$work/munge/munge.key"
chmod 700 "$work/munge"
munged --force --foreground --key-file="$work/munge/munge.key" --socket="$work/munge/munge.socket" \
  --pid-file="$work/munge/munged.pid" --seed-file="$work/munge/seed" --log-file="$work/log/munged.log" \
  >"$work/log/munged.out" 2>&1 &
pids+=($!)
for _ in $(seq 100); do [ -S "$work/munge/munge.socket" ] && break; sleep 0.1; done
[ -S "$work/munge/munge.socket" ] || { cat "$work/log/munged.log"; echo "FAIL: munged did not start"; exit 1; }

host=$(hostname -s)
cpus=$(nproc)
port=$((20000 + RANDOM % 20000))
cat >"$work/slurm.conf" <<CONF
ClusterName=msvs-test
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$work/munge/munge.socket
CredType=cred/munge
SlurmctldPort=$port
SlurmdPort=$((port + 1))
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/log/slurmctld.log
SlurmdLogFile=$work/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobContainerType=job_container/none
SwitchType=switch/none
MpiDefault=none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
NodeName=$host CPUs=$cpus State=UNKNOWN
PartitionName=test Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF="$work/slurm.conf"
slurmctld -D -f "$SLURM_CONF" >"$work/log/slurmctld.out" 2>&1 &
pids+=($!)
slurmd -D -f "$SLURM_CONF" >"$work/log/slurmd.out" 2>&1 &
pids+=($!)
up=0
for _ in $(seq 200); do
  if sinfo -h -o "%t" 2>/dev/null | grep -Eq "idle|mix|alloc"; then up=1; break; fi
  sleep 0.2
done
[ "$up" = 1 ] || { tail -20 "$work"/log/*; echo "FAIL: the node did not come up"; exit 1; }
echo "slurm: one node ($host, $cpus CPUs) up"

# The array: 4 shards of the small plan, each task one CPU.
t0=$(date +%s)
cd "$src"
MSVS_LAB="$lab" MSVS_LOOKAT_OUT="$work/lookat" MSVS_LOOKAT_ARGS="${plan[*]}" \
  sbatch --wait --array=1-4 --output="$work/log/task-%a.log" "$src/scripts/slurm/bench-lookat.sbatch" \
  >"$work/log/sbatch.out" 2>&1 || { cat "$work/log/sbatch.out" "$work"/log/task-*.log; echo "FAIL: the array job failed"; exit 1; }
echo "slurm: the 4-task array done in $(( $(date +%s) - t0 )) s: $(cat "$work/log/sbatch.out" | tr '\n' ' ')"
"$lab" bench merge "$work"/lookat/shard-{1,2,3,4} --out "$work/merged"
"$lab" bench lookat "${plan[@]}" --quiet --jobs "$cpus" --out "$work/sequential" >/dev/null
python3 - "$work/merged/results.json" "$work/sequential/results.json" <<'PY'
import json, sys
def strip(j):
    j.pop("elapsed_s", None)
    for r in j["runs"]:
        r.pop("wall_s", None)
    return j
a, b = (strip(json.load(open(p))) for p in sys.argv[1:3])
if a != b:
    for ra, rb in zip(a["runs"], b["runs"]):
        if ra != rb:
            sys.exit(f"FAIL: run {ra['id']} differs:\n  merged     {ra}\n  sequential {rb}")
    sys.exit("FAIL: the merged results differ from the sequential run's")
n = len(a["runs"])
if n == 0 or sum(r["success"] for r in a["runs"]) == 0:
    sys.exit(f"FAIL: {n} runs, none a success: the plan did not run")
print(f"PASS: {n} runs merged from 4 Slurm shards equal the sequential run's (timings aside), "
      f"{sum(r['success'] for r in a['runs'])} successes")
PY
