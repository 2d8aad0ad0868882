#!/usr/bin/env bash
# The project's Table I(a) on the procedural benchmark (not a test): the trained reference
# model at full precision, its FFN quantized to Q8_0, Q4_0, IQ4_NL and Q2_K (`edgevln quantize`,
# FFN policy) and fake-quantized to the int8/int4/nf4/int2 grids (`--fake`, stored F16), each
# evaluated in closed loop on the first N procedural val_unseen episodes (seed 0) through the
# real driver with the reference settings (`edgevln demo --model-dir`). Prints one table row per
# variant: LLM file size, SR, OSR, SPL, NE and the mean step latency. Also runs the random and
# forward-only baselines on the same episodes.
#
#   bench/reference-sweep.sh BUILD_DIR TRAINED_LLM VISION [EPISODES=200] [WORK_DIR]
set -euo pipefail
build=${1:?usage: bench/reference-sweep.sh BUILD_DIR TRAINED_LLM VISION [EPISODES] [WORK_DIR]}
llm=${2:?trained LLM GGUF (full precision)}
vision=${3:?vision GGUF}
episodes=${4:-200}
work=${5:-$build/reference-sweep}
tool=$build/bin/edgevln
mkdir -p "$work"

variant() {  # NAME QUANTIZE_ARGS...
  local name=$1; shift
  local dir=$work/$name
  mkdir -p "$dir"
  if [ "$#" -eq 0 ]; then cp "$llm" "$dir/llm.gguf"; else "$tool" quantize "$llm" "$dir/llm.gguf" "$@" >/dev/null; fi
  cp "$vision" "$dir/vision.gguf"
  "$tool" demo --model-dir "$dir" --episodes "$episodes" --out "$dir/demo" --threads 1 >"$dir/demo.txt"
  local mb sr
  mb=$(awk -v b="$(stat -c %s "$dir/llm.gguf")" 'BEGIN { printf "%.1f", b / 1e6 }')
  row=$(grep '^driver ' "$dir/demo.txt")
  step=$(grep -o 'total [0-9.]*' "$dir/demo.txt" | head -1 | cut -d' ' -f2)
  echo "$name | $mb MB | $row | $step ms/step"
}

echo "variant | LLM file | agent episodes SR OSR SPL NE TL nDTW steps | latency"
variant full
for t in q8_0 q4_0 iq4_nl q2_k; do variant "ffn-$t" --type "$t"; done
for g in int8 int4 nf4 int2; do variant "fake-$g" --fake "$g"; done
for agent in random forward; do
  "$tool" eval --episodes "$work/full/demo/val_unseen.json.gz" --agent "$agent" --limit "$episodes" \
    --out "$work/$agent" | grep "^$agent "
done
