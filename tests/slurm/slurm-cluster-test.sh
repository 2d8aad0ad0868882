#!/usr/bin/env bash
# A split evaluation on a real one-node Slurm cluster started here on loopback (Debian's
# munged, slurmctld and slurmd, configured in a scratch folder):
#   1. scripts/slurm/submit-eval.sh runs 40 episodes as 4 array tasks plus the merge job; the
#      merged results equal a single-process `edgevln eval` of the same episodes (all fields
#      but the wall time);
#   2. a second split run has task 1 cancelled mid-run (after its first episode), then resubmitted
#      alone with --only 1: the merged results again equal the single run, with no episode lost
#      or duplicated.
# Every daemon it started is stopped on exit.
#   tests/slurm/slurm-cluster-test.sh EDGEVLN SOURCE_DIR SCRATCH
set -euo pipefail
edgevln="$(realpath "$1")" source_dir="$(realpath "$2")" scratch="$3"
for program in munged slurmctld slurmd sbatch squeue scancel sinfo python3; do
  if ! command -v "$program" >/dev/null && [[ ! -x "/usr/sbin/$program" ]]; then
    echo "FAIL: $program is not installed (scripts/install-deps.sh --slurm installs it)" >&2
    exit 1
  fi
done
export PATH="$PATH:/usr/sbin"
rm -rf "$scratch"
mkdir -p "$scratch"/{munge,state,spool,log}
scratch="$(realpath "$scratch")"
cd "$scratch"

node="$(hostname -s)"
port=$((20000 + $$ % 20000))
dd if=/dev/urandom of=munge/munge.key bs=1024 count=1 status=none
chmod 600 munge/munge.key
cat >slurm.conf <<EOF
ClusterName=edgevln-test
SlurmctldHost=$node(127.0.0.1)
SlurmctldPort=$port
SlurmdPort=$((port + 1))
AuthType=auth/munge
AuthInfo=socket=$scratch/munge/munge.socket
CredType=cred/munge
SlurmUser=$(id -un)
SlurmdUser=$(id -un)
StateSaveLocation=$scratch/state
SlurmdSpoolDir=$scratch/spool
SlurmctldPidFile=$scratch/slurmctld.pid
SlurmdPidFile=$scratch/slurmd.pid
SlurmctldLogFile=$scratch/log/slurmctld.log
SlurmdLogFile=$scratch/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/filetxt
JobCompLoc=$scratch/log/jobcomp.txt
SwitchType=switch/none
ReturnToService=2
NodeName=$node NodeAddr=127.0.0.1 CPUs=$(nproc) State=UNKNOWN
PartitionName=test Nodes=$node Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF="$scratch/slurm.conf"

stop_daemons() {
  for pid_file in slurmd.pid slurmctld.pid munge/munged.pid; do
    [[ -f "$scratch/$pid_file" ]] || continue
    pid="$(cat "$scratch/$pid_file")"
    kill "$pid" 2>/dev/null || true
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -9 "$pid" 2>/dev/null || true
  done
}
show_logs() {
  echo "--- slurm logs ($scratch/log) ---" >&2
  tail -n 20 "$scratch"/log/*.log "$scratch"/out/*/slurm/*.out 2>/dev/null >&2 || true
}
trap 'status=$?; [[ $status -ne 0 ]] && show_logs; stop_daemons; exit $status' EXIT

munged --force --key-file="$scratch/munge/munge.key" --socket="$scratch/munge/munge.socket" \
  --pid-file="$scratch/munge/munged.pid" --log-file="$scratch/munge/munged.log" \
  --seed-file="$scratch/munge/munge.seed"
slurmctld -i
slurmd -N "$node"
for _ in $(seq 100); do
  sinfo -h -o %T 2>/dev/null | grep -q idle && break
  sleep 0.2
done
sinfo -h -o %T | grep -q idle || { echo "FAIL: the node did not come up" >&2; exit 1; }
echo "cluster up: node $node, slurmctld port $port"

# Seconds since the start, for the progress lines.
start=$SECONDS
say() { echo "[$((SECONDS - start)) s] $*"; }

"$edgevln" episodes --split val_unseen --count 40 --seed 0 --out "$scratch/episodes.json.gz" \
  >/dev/null 2>&1
model="$source_dir/data/reference-model"
eval_args=(--agent driver --model "$model/llm.gguf" --vision "$model/vision.gguf" --width 160
  --height 120 --threads 1)
"$edgevln" eval --episodes "$scratch/episodes.json.gz" --out "$scratch/out/single" \
  "${eval_args[@]}" >"$scratch/log/single.txt" 2>&1
say "single-process run done"

# A job has ended once squeue (pending and running jobs only) no longer lists it.
job_done() { ! squeue -h -j "$1" 2>/dev/null | grep -q .; }
wait_for_job() {
  for _ in $(seq 1500); do
    job_done "$1" && return 0
    sleep 0.2
  done
  echo "FAIL: job $1 did not end within 300 s" >&2
  squeue >&2
  return 1
}
# The job's final state from the completion log.
job_state() { grep -h "JobId=$1 " "$scratch/log/jobcomp.txt" | sed -n 's/.*JobState=\([A-Z_]*\).*/\1/p' | tail -n 1; }

same_results() {
  python3 - "$1" "$2" <<'PY'
import json, sys
def load(path):
    rows = {}
    for line in open(path):
        r = json.loads(line)
        r.pop("wall_s")
        if r["episode_id"] in rows:
            sys.exit(f"{path}: episode {r['episode_id']} twice")
        rows[r["episode_id"]] = r
    return rows
a, b = load(sys.argv[1]), load(sys.argv[2])
if a.keys() != b.keys():
    sys.exit(f"episodes differ: {sorted(a.keys() ^ b.keys())}")
bad = [k for k in a if a[k] != b[k]]
if bad:
    sys.exit(f"{len(bad)} episodes differ, e.g. {bad[0]}: {a[bad[0]]} vs {b[bad[0]]}")
print(f"{len(a)} episodes equal")
PY
}

submit=("$source_dir/scripts/slurm/submit-eval.sh" --tasks 4 --edgevln "$edgevln")

# 1. The split run.
"${submit[@]}" "$scratch/episodes.json.gz" "$scratch/out/split" "${eval_args[@]}"
read -r eval_job merge_job <"$scratch/out/split/slurm-jobs"
wait_for_job "$eval_job"
wait_for_job "$merge_job"
[[ "$(job_state "$merge_job")" == COMPLETED ]] ||
  { echo "FAIL: merge job $merge_job: $(job_state "$merge_job")" >&2; exit 1; }
say "split run: array $eval_job and merge $merge_job completed"
same_results "$scratch/out/single/results.jsonl" "$scratch/out/split/merged/results.jsonl"
[[ -s "$scratch/out/split/report.html" ]] || { echo "FAIL: the merge job wrote no report" >&2; exit 1; }
for i in 0 1 2 3; do
  [[ -s "$scratch/out/split/results-shard-$i-of-4.jsonl" ]] ||
    { echo "FAIL: shard $i wrote no results" >&2; exit 1; }
done

# 2. Task 1 cancelled after its first episode, then resubmitted alone.
"${submit[@]}" "$scratch/episodes.json.gz" "$scratch/out/cancel" "${eval_args[@]}"
read -r eval_job merge_job <"$scratch/out/cancel/slurm-jobs"
shard1="$scratch/out/cancel/results-shard-1-of-4.jsonl"
started=0
for _ in $(seq 1500); do
  if [[ -f "$shard1" ]] && [[ "$(wc -l <"$shard1")" -ge 1 ]]; then started=1; break; fi
  sleep 0.2
done
((started)) || { echo "FAIL: task 1 wrote no result within 300 s" >&2; exit 1; }
scancel "${eval_job}_1"
wait_for_job "$eval_job"
expected1="$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["expected"])' \
  "$scratch/out/cancel/run-shard-1-of-4.json")"
done1="$(wc -l <"$shard1")"
say "task 1 cancelled with $done1 of $expected1 episodes done"
[[ "$done1" -lt "$expected1" ]] ||
  { echo "FAIL: task 1 finished ($done1 of $expected1) before it was cancelled" >&2; exit 1; }
wait_for_job "$merge_job"
[[ "$(job_state "$merge_job")" != COMPLETED ]] ||
  { echo "FAIL: the merge ran although task 1 was cancelled" >&2; exit 1; }
[[ ! -e "$scratch/out/cancel/merged/results.jsonl" ]] ||
  { echo "FAIL: a merged file exists for an incomplete run" >&2; exit 1; }
# The merge refuses the incomplete run.
if "$edgevln" merge "$scratch/out/cancel" --complete >/dev/null 2>"$scratch/log/merge-refused.txt"; then
  echo "FAIL: merge --complete accepted a run with a cancelled shard" >&2
  exit 1
fi
grep -q "episodes have results" "$scratch/log/merge-refused.txt"

"${submit[@]}" --only 1 "$scratch/episodes.json.gz" "$scratch/out/cancel" "${eval_args[@]}"
read -r eval_job merge_job <"$scratch/out/cancel/slurm-jobs"
wait_for_job "$eval_job"
wait_for_job "$merge_job"
[[ "$(job_state "$merge_job")" == COMPLETED ]] ||
  { echo "FAIL: merge job $merge_job after the resubmission: $(job_state "$merge_job")" >&2; exit 1; }
[[ "$(wc -l <"$shard1")" -eq "$expected1" ]] ||
  { echo "FAIL: shard 1 holds $(wc -l <"$shard1") lines, expected $expected1" >&2; exit 1; }
same_results "$scratch/out/single/results.jsonl" "$scratch/out/cancel/merged/results.jsonl"
say "resubmitted task 1 resumed: no episode lost or duplicated"
echo "PASS"
