#!/usr/bin/env bash
# One shard of a split `edgevln eval` per Slurm array task; submitted by submit-eval.sh.
#   sbatch --array=0-(N-1) eval-array.sbatch EDGEVLN N EPISODES OUT [eval arguments...]
# Task i runs shard i of N (`--shard auto/N`: the index from SLURM_ARRAY_TASK_ID, so a task
# resubmitted alone is still shard i of N), whole scenes per shard (`--shard-by scene`), with
# one ggml thread per CPU Slurm gave it unless the arguments name --threads. The shards write
# results-shard-i-of-N.jsonl into OUT side by side; a rerun of a task resumes its shard.
#SBATCH --job-name=edgevln-eval
#SBATCH --cpus-per-task=1
#SBATCH --open-mode=append
set -euo pipefail
if [[ $# -lt 4 || -z "${SLURM_ARRAY_TASK_ID:-}" ]]; then
  echo "usage: sbatch --array=0-(N-1) $0 EDGEVLN N EPISODES OUT [eval arguments...]" >&2
  exit 2
fi
edgevln="$1" tasks="$2" episodes="$3" out="$4"
shift 4
threads=(--threads "${SLURM_CPUS_PER_TASK:-1}")
for arg in "$@"; do [[ "$arg" == --threads* ]] && threads=(); done
echo "edgevln eval: shard ${SLURM_ARRAY_TASK_ID}/${tasks} of $episodes on $(hostname) (job ${SLURM_JOB_ID})"
exec "$edgevln" eval --episodes "$episodes" --out "$out" --shard "auto/$tasks" --shard-by scene \
  "${threads[@]}" "$@"
