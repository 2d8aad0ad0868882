#!/usr/bin/env bash
# Conversion and quantization figures of the 8B shape (not a test; docs/quantization.md,
# "Figures"): a random StreamVLN-8B checkpoint in the Hugging Face layout (~16 GB of BF16
# safetensors), converted to F16 with `edgevln convert`, then quantized FFN-only to Q8_0, Q4_0,
# IQ4_NL and Q2_K with `edgevln quantize`. Prints file sizes, wall time and peak RSS of each
# step. Needs ~45 GB of free disk; deletes what it writes.
#
#   bench/quantize-8b.sh BUILD_DIR [WORK_DIR]
# BUILD_DIR holds bin/edgevln.
set -euo pipefail
build=${1:?usage: bench/quantize-8b.sh BUILD_DIR [WORK_DIR]}
work=${2:-$build/bench-8b}
root=$(cd "$(dirname "$0")/.." && pwd)
tool=$build/bin/edgevln
vocab=$root/third_party/llama.cpp/models/ggml-vocab-qwen2.gguf
gguf_py=$root/third_party/llama.cpp/gguf-py
python=${EDGEVLN_REFERENCE_PYTHON:-/usr/bin/python3}
mkdir -p "$work"
trap 'rm -rf "$work"' EXIT
df -h "$work" | tail -1

gb() { awk -v b="$(stat -c %s "$1")" 'BEGIN { printf "%.2f", b / 1e9 }'; }
timed() {  # wall seconds and peak RSS of a command, from /usr/bin/time when present
  local label=$1; shift
  local start=$(date +%s.%N)
  if [ -x /usr/bin/time ]; then
    /usr/bin/time -f "$label: peak RSS %M KB" "$@"
  else
    "$@"
  fi
  echo "$label: $(awk -v s="$start" -v e="$(date +%s.%N)" 'BEGIN { printf "%.1f", e - s }') s wall"
}

timed "write HF checkpoint" "$python" "$root/tests/parity/hf_checkpoint.py" "$work/hf" \
  --size streamvln-8b --fast --vocab "$vocab" --gguf-py "$gguf_py"
du -sh "$work/hf"
timed "convert f16" "$tool" convert "$work/hf" --out "$work/f16" --type f16
rm -rf "$work/hf"
vision=$(gb "$work/f16/vision.gguf")
echo "F16 (= BF16 bytes): llm $(gb "$work/f16/llm.gguf") GB + vision $vision GB"
for t in q8_0 q4_0 iq4_nl q2_k; do
  timed "quantize $t" "$tool" quantize "$work/f16/llm.gguf" "$work/llm-$t.gguf" --type "$t"
  echo "$t: llm $(gb "$work/llm-$t.gguf") GB + vision $vision GB"
  rm -f "$work/llm-$t.gguf"
done
