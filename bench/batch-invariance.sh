#!/usr/bin/env bash
# Are the logits the same whatever the batch split? bench-batch-invariance on the driver's step-0
# prompt of the shipped episode, on the tiny backbone and on mid-size ones (StreamVLN-8B widths,
# 4+4 layers) whose FFN is IQ4_NL, F32, and F32 with every other matrix F32 too; each with the
# default and the exact attention, and the IQ4_NL one also without repacking. The F32 files
# take 5.7 and 8.1 GB. Usage: bench/batch-invariance.sh [BUILD_DIR]
set -euo pipefail
build="${1:-build}"
root="$(cd "$(dirname "$0")/.." && pwd)"
work="${EDGEVLN_BENCH_DIR:-out/bench}"
bin="$build/bin"
frames="$root/data/bench-episode"
mid="--preset streamvln-8b --llm-layers 4 --vision-layers 4"
mkdir -p "$work"
"$bin/edgevln" synth --preset tiny --out "$work/tiny" >/dev/null
"$bin/edgevln" synth $mid --ffn-type iq4_nl --out "$work/mid" >/dev/null
"$bin/edgevln" synth $mid --ffn-type f32 --parts llm --out "$work/mid-f32ffn" >/dev/null
"$bin/edgevln" synth $mid --ffn-type f32 --weight-type f32 --parts llm --out "$work/mid-f32" >/dev/null
run() { "$bin/bench-batch-invariance" "$1/llm.gguf" "$2/vision.gguf" "$frames" 4 "${@:3}"; echo; }
for attention in "" exact; do
  run "$work/tiny" "$work/tiny" $attention
  run "$work/mid" "$work/mid" $attention
  run "$work/mid" "$work/mid" $attention no-repack
  run "$work/mid-f32ffn" "$work/mid" $attention
  run "$work/mid-f32" "$work/mid" $attention
done
