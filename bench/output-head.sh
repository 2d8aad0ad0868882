#!/usr/bin/env bash
# The restricted output head (the grammar's 5 logits) against llama.cpp's full head, side by
# side on the shipped 89-frame episode (data/bench-episode): the shipped reference model, and a
# mid-size backbone (StreamVLN-8B widths, 4+4 layers, IQ4_NL FFN, untrained, chunks held at
# 4; it answers STOP in its first chunk, so its figure is one model call). Runs alternate between the two settings; it prints the median over runs of each run's
# mean ms/step, their ratio, and whether the last run's step logs are identical with the
# timings left out.
# Usage: bench/output-head.sh [BUILD_DIR [REPEATS [THREADS]]]; timings need an idle machine.
set -euo pipefail
build="${1:-build}"
repeats="${2:-3}"
((repeats >= 1)) || { echo "REPEATS must be >= 1" >&2; exit 1; }
threads="${3:-1}"
root="$(cd "$(dirname "$0")/.." && pwd)"
work="${EDGEVLN_BENCH_DIR:-out/bench}"
bin="$build/bin/edgevln"
frames="$root/data/bench-episode"
mkdir -p "$work"

median() { sort -g | awk '{v[NR] = $1} END {print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2}'; }
untimed() { sed -E 's/"ms":\{[^}]*\},?//' "$1"; }
# Mean of the steps' ms.total in a step log.
ms_per_step() { grep -o '"total":[0-9.e+-]*' "$1" | awk -F: '{s += $2} END {printf "%.3f", s / NR}'; }

compare() {
  local name="$1"; shift
  local restricted=() full=()
  for ((r = 0; r < repeats; r++)); do
    for head in restricted full; do
      local flag=""
      [[ $head == full ]] && flag="--full-head"
      if ! "$bin" run "$@" --frames "$frames" --threads "$threads" $flag \
        --out "$work/head-$head.jsonl" >"$work/head-$head.log" 2>&1; then
        cat "$work/head-$head.log" >&2
        exit 1
      fi
      local ms
      ms=$(ms_per_step "$work/head-$head.jsonl")
      if [[ $head == full ]]; then full+=("$ms"); else restricted+=("$ms"); fi
    done
  done
  local mr mf same
  mr=$(printf '%s\n' "${restricted[@]}" | median)
  mf=$(printf '%s\n' "${full[@]}" | median)
  if cmp -s <(untimed "$work/head-restricted.jsonl") <(untimed "$work/head-full.jsonl"); then
    same=yes
  else
    same=NO
  fi
  printf '%-28s restricted %6.2f ms/step  full %6.2f ms/step  full/restricted %.2fx  identical steps: %s\n' \
    "$name" "$mr" "$mf" "$(awk -v a="$mf" -v b="$mr" 'BEGIN {print a / b}')" "$same"
}

echo "output head, $repeats runs each, $threads thread(s), 89 frames"
compare "shipped (tied Q3_K table)" --model "$root/data/reference-model/llm.gguf" \
  --vision "$root/data/reference-model/vision.gguf"
"$bin" synth --preset streamvln-8b --llm-layers 4 --vision-layers 4 --ffn-type iq4_nl \
  --out "$work/mid" >/dev/null 2>&1
compare "mid-size (3584 wide)" --model "$work/mid/llm.gguf" --vision "$work/mid/vision.gguf" \
  --constrain --min-chunk 4 --max-chunk 4
