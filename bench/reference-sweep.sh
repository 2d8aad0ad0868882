#!/usr/bin/env bash
# The project's Table I(a) on the procedural benchmark (not a test): the trained reference
# model at full precision, its FFN quantized to Q8_0, Q4_0, IQ4_NL and Q2_K (`edgevln quantize`,
# FFN policy) and fake-quantized to the int8/int4/nf4/int2 grids (`--fake`, stored F16), each
# evaluated in closed loop on the first N procedural val_unseen episodes (seed 0) through the
# real driver with the reference settings (`edgevln demo --model-dir`). Prints one table row per
# variant: LLM file size, SR, OSR, SPL, NE and the mean step latency (over the steps of every
# run of this script that ran some). Also runs the random and forward-only baselines on the
# same episodes.
#
#   bench/reference-sweep.sh BUILD_DIR TRAINED_LLM VISION [EPISODES=200] [WORK_DIR] [LANES=1]
#
# Each evaluation runs on one thread; LANES of them run at once (2 on a 2-core machine: one
# thread each, so ggml's spinning workers do not contend). A rerun resumes every variant where
# its evaluation stopped (`edgevln demo` resumes its --out), so the 1839-episode table can be
# built over several runs of this script. Rows print in the fixed order whatever the lanes. Each
# variant's progress and errors go to WORK_DIR/NAME/demo.log.
set -euo pipefail
usage="usage: bench/reference-sweep.sh BUILD_DIR TRAINED_LLM VISION [EPISODES] [WORK_DIR] [LANES]"
build=${1:?$usage}
llm=${2:?trained LLM GGUF (full precision)}
vision=${3:?vision GGUF}
episodes=${4:-200}
work=${5:-$build/reference-sweep}
lanes=${6:-1}
[[ $lanes =~ ^[1-9][0-9]*$ ]] || { echo "reference-sweep: LANES must be a positive integer; $usage" >&2; exit 2; }
tool=$build/bin/edgevln
mkdir -p "$work"

variant() {  # NAME QUANTIZE_ARGS...; writes the variant's row to WORK/NAME/row.txt
  local name=$1; shift
  local dir=$work/$name
  mkdir -p "$dir"
  local log=$dir/demo.log
  [ -d "$dir/demo" ] || : >"$dir/latency.txt"  # a variant started over forgets older runs
  echo "reference-sweep: $name started (progress: $log)" >&2
  if ! {
    if [ "$#" -eq 0 ]; then cp "$llm" "$dir/llm.gguf"; else "$tool" quantize "$llm" "$dir/llm.gguf" "$@" >/dev/null; fi &&
      cp "$vision" "$dir/vision.gguf" &&
      "$tool" demo --model-dir "$dir" --episodes "$episodes" --out "$dir/demo" --threads 1 >"$dir/demo.txt"
  } 2>"$log"; then
    echo "reference-sweep: $name failed, see $log" >&2
    return 1
  fi
  # A run's latency covers only the steps it ran: keep "steps mean_ms" per run and report
  # the step-weighted mean over all of them (none when no run recorded one).
  sed -n 's/^latency per step (mean over \([0-9]*\) steps, ms): total \([0-9.]*\).*/\1 \2/p' \
    "$dir/demo.txt" >>"$dir/latency.txt"
  local mb row step
  mb=$(awk -v b="$(stat -c %s "$dir/llm.gguf")" 'BEGIN { printf "%.1f", b / 1e6 }')
  row=$(grep '^driver ' "$dir/demo.txt")
  step=$(awk '{ n += $1; t += $1 * $2 }
    END { if (n) printf "%.2f ms/step over %d steps", t / n, n; else printf "no latency recorded" }' \
    "$dir/latency.txt")
  echo "$name | $mb MB | $row | $step" >"$dir/row.txt"
  echo "reference-sweep: $name done" >&2
}

names=(full)
args=("")
for t in q8_0 q4_0 iq4_nl q2_k; do names+=("ffn-$t"); args+=("--type $t"); done
for g in int8 int4 nf4 int2; do names+=("fake-$g"); args+=("--fake $g"); done

pids=()
status=0
for i in "${!names[@]}"; do
  while [ "$(jobs -rp | wc -l)" -ge "$lanes" ]; do wait -n || status=1; done
  # shellcheck disable=SC2086  # the quantize arguments are words
  variant "${names[$i]}" ${args[$i]} &
  pids+=($!)
done
for pid in "${pids[@]}"; do wait "$pid" || status=1; done
[ "$status" -eq 0 ] || { echo "reference-sweep: a variant failed (its demo.log says why)" >&2; exit 1; }

echo "variant | LLM file | agent episodes SR OSR SPL NE TL nDTW steps | latency"
for name in "${names[@]}"; do cat "$work/$name/row.txt"; done
for agent in random forward; do
  "$tool" eval --episodes "$work/full/demo/val_unseen.json.gz" --agent "$agent" --limit "$episodes" \
    --out "$work/$agent" | grep "^$agent "
done
