#!/usr/bin/env bash
# Submits a split `edgevln eval` to Slurm: an array job of N shards (eval-array.sbatch), then
# a merge job that runs once all of them succeeded (merge.sbatch). Prints both job ids.
#
#   scripts/slurm/submit-eval.sh [--tasks N] [--only LIST] [--edgevln PATH] [--partition P]
#       [--cpus-per-task C] [--logs DIR] EPISODES OUT [eval arguments...]
#
#   --tasks N          shards (default 4)
#   --only LIST        resubmit only these array tasks (Slurm's --array syntax, e.g. 1,3), say
#                      after a cancelled or failed task; they resume their shards
#   --edgevln PATH     the binary (default: edgevln on PATH)
#   --cpus-per-task C  CPUs per shard, and its --threads (default 1)
#   --logs DIR         Slurm's output files (default OUT/slurm)
# Extra sbatch options: $EDGEVLN_SBATCH_ARGS (e.g. "--time=02:00:00 --mem=4G").
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
tasks=4 only="" edgevln="" partition="" cpus=1 logs=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    --tasks) tasks="$2"; shift 2 ;;
    --only) only="$2"; shift 2 ;;
    --edgevln) edgevln="$2"; shift 2 ;;
    --partition) partition="$2"; shift 2 ;;
    --cpus-per-task) cpus="$2"; shift 2 ;;
    --logs) logs="$2"; shift 2 ;;
    -h|--help) sed -n '2,14p' "$0"; exit 0 ;;
    *) break ;;
  esac
done
if [[ $# -lt 2 ]]; then
  echo "usage: $0 [options] EPISODES OUT [eval arguments...] (--help)" >&2
  exit 2
fi
if ! [[ "$tasks" =~ ^[1-9][0-9]*$ ]]; then
  echo "$0: --tasks: expected a whole number >= 1, got '$tasks'" >&2
  exit 2
fi
episodes="$(realpath "$1")" out="$(realpath -m "$2")"
shift 2
[[ -f "$episodes" ]] || { echo "$0: $episodes: no such episodes file" >&2; exit 2; }
edgevln="$(command -v "${edgevln:-edgevln}" || true)"
[[ -x "$edgevln" ]] || { echo "$0: no edgevln binary (give --edgevln PATH)" >&2; exit 2; }
edgevln="$(realpath "$edgevln")"
logs="${logs:-$out/slurm}"
mkdir -p "$out" "$logs"

common=(--parsable --cpus-per-task="$cpus")
[[ -n "$partition" ]] && common+=(--partition="$partition")
# shellcheck disable=SC2206
[[ -n "${EDGEVLN_SBATCH_ARGS:-}" ]] && common+=($EDGEVLN_SBATCH_ARGS)

array="${only:-0-$((tasks - 1))}"
eval_job="$(sbatch "${common[@]}" --array="$array" --output="$logs/eval-%A_%a.out" \
  "$here/eval-array.sbatch" "$edgevln" "$tasks" "$episodes" "$out" "$@")"
# A task that fails or is cancelled cancels the merge rather than leaving it pending forever.
merge_job="$(sbatch "${common[@]}" --dependency="afterok:${eval_job%%;*}" --kill-on-invalid-dep=yes \
  --output="$logs/merge-%j.out" "$here/merge.sbatch" "$edgevln" "$out")"
echo "eval array job ${eval_job%%;*} (tasks $array of $tasks), merge job ${merge_job%%;*}"
echo "${eval_job%%;*} ${merge_job%%;*}" >"$out/slurm-jobs"
