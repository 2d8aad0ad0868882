#!/usr/bin/env bash
# The three driver strategies (faithful, fast, pipelined) on the shipped 89-frame procedural
# episode (data/bench-episode), on the tiny backbone and on a mid-size one (StreamVLN-8B widths
# at 4 LLM and 4 vision layers, IQ4_NL FFN), tapping hidden_states[3]. Chunks are held at 4
# actions, as a trained StreamVLN answers. The replay waits an action period after each step
# (500 ms on the mid-size backbone, as a legged robot; 100 ms on the tiny one, whose calls take
# milliseconds), during which the pipelined strategy works.
# Usage: bench/driver.sh [BUILD_DIR [MID_REPEATS]]; timings need an idle machine.
set -euo pipefail
build="${1:-build}"
mid_repeats="${2:-1}"
root="$(cd "$(dirname "$0")/.." && pwd)"
work="${EDGEVLN_BENCH_DIR:-out/bench}"
bin="$build/bin"
frames="$root/data/bench-episode"
mkdir -p "$work"
"$bin/edgevln" synth --preset tiny --out "$work/tiny" >/dev/null
echo "== tiny backbone"
"$bin/bench-driver-strategies" "$work/tiny/llm.gguf" "$work/tiny/vision.gguf" "$frames" 3 3 \
  --action-period-ms 100
"$bin/edgevln" synth --preset streamvln-8b --llm-layers 4 --vision-layers 4 --ffn-type iq4_nl --out "$work/mid" >/dev/null
echo "== mid-size backbone (3584 wide, 4+4 layers, IQ4_NL FFN)"
"$bin/bench-driver-strategies" "$work/mid/llm.gguf" "$work/mid/vision.gguf" "$frames" 3 "$mid_repeats" || true
echo "== mid-size backbone, exact attention (F32 KV, no flash attention)"
"$bin/bench-driver-strategies" "$work/mid/llm.gguf" "$work/mid/vision.gguf" "$frames" 3 "$mid_repeats" exact || true
