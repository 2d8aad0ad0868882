#!/usr/bin/env bash
# After every shard of a split evaluation: the merged results and the report.
#   sbatch --dependency=afterok:ARRAY_JOB merge.sbatch EDGEVLN OUT
# `merge --complete` fails, writing nothing, unless every shard ran to its end; the merged
# run goes to OUT/merged (results.jsonl, summary.json), the page to OUT/report.html.
#SBATCH --job-name=edgevln-merge
#SBATCH --cpus-per-task=1
set -euo pipefail
if [[ $# -ne 2 ]]; then
  echo "usage: sbatch $0 EDGEVLN OUT" >&2
  exit 2
fi
edgevln="$1" out="$2"
"$edgevln" merge "$out" --out "$out/merged" --complete
"$edgevln" report "$out" --out "$out/report.html"
