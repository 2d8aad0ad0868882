#!/usr/bin/env bash
# Micro-benchmarks: vision frames/s on the tiny and the StreamVLN-8B vision shape, and the
# cost of the hidden-state tap. Usage: bench/microbenchmarks.sh [BUILD_DIR] [FRAMES]
set -euo pipefail
build="${1:-build}"
frames="${2:-5}"
work="${EDGEVLN_BENCH_DIR:-out/bench}"
bin="$build/bin"
"$bin/edgevln" synth --preset tiny --out "$work/tiny" >/dev/null
"$bin/edgevln" synth --preset streamvln-8b --parts vision --out "$work/8b" >/dev/null
echo "== vision throughput ($(nproc) threads)"
"$bin/bench-vision-throughput" "$work/tiny/vision.gguf" 50
"$bin/bench-vision-throughput" "$work/8b/vision.gguf" "$frames"
echo "== vision throughput, 1 thread"
"$bin/bench-vision-throughput" "$work/tiny/vision.gguf" 50 1
echo "== tap cost"
"$bin/bench-tap-cost" "$work/tiny/llm.gguf" 3 20
