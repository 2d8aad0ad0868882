#!/usr/bin/env bash
# The Jetson's CPU under emulation: cross-compiles EdgeVLN and llama.cpp for aarch64
# (cmake/toolchains/aarch64-linux-gnu.cmake), runs the numeric suites under qemu-aarch64, then
# drives the shipped model (one thread on both machines: the flash-attention split depends on the
# thread count, docs/results.md) over the bench episode and over procedural val_unseen episodes on
# this machine and under emulation, and compares actions and decision margins
# (tests/arm/compare_runs.py: it fails on the bench episode's actions or a margin moved past
# its bound, and reports the episodes). Usage: scripts/arm-check.sh [--quick] [X86_BUILD] [ARM_BUILD]
# Emulation is slow where the code computes in FP16 (qemu runs half-precision arithmetic in
# software): the vision suite ran over 10 minutes here against 1.7 s natively, and an episode
# of the shipped model takes about 40x its native time. --quick (CI) runs the model and
# pruning suites (less the one test that encodes through an F16 tower), the bench episode's
# replay (the whole driver with the restricted head) and 1 episode; the full check runs all
# five suites and 20 episodes: hours on 2 cores (the 20 episodes alone, 3797 steps, about 100 min
# at the 1.6 s per step measured).
# Environment: EDGEVLN_ARM_EPISODES (default 20, --quick 1), EDGEVLN_ARM_WORK (default
# ARM_BUILD/arm-check).
set -euo pipefail
cd "$(dirname "$0")/.."
quick=0
if [[ "${1:-}" == --quick ]]; then
  quick=1
  shift
fi
x86="${1:-build}"
arm="${2:-build-arm}"
episodes="${EDGEVLN_ARM_EPISODES:-$((quick ? 1 : 20))}"
suites=(model_tests vision_tests llm_tests driver_tests prune_tests)
filter="*"
if ((quick)); then
  suites=(model_tests prune_tests)
  filter="-Backbone.SynthImageSizeOverrideGivesTheLargerGrid"
fi
work="${EDGEVLN_ARM_WORK:-$arm/arm-check}"
model=data/reference-model
emulator=(qemu-aarch64 -cpu cortex-a76 -L /usr/aarch64-linux-gnu)
launcher=()
command -v ccache >/dev/null && launcher=(-DCMAKE_C_COMPILER_LAUNCHER=ccache -DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
now() { date +%s; }

start=$(now)
cmake -S . -B "$arm" -G Ninja -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_TOOLCHAIN_FILE="$PWD/cmake/toolchains/aarch64-linux-gnu.cmake" \
  -DEDGEVLN_BUILD_BENCH=OFF "${launcher[@]}" >/dev/null
cmake --build "$arm" -j "$(nproc)" --target edgevln-cli "${suites[@]}"
readelf -h "$arm/bin/edgevln" | grep -q "Machine: *AArch64" || { echo "arm-check: $arm/bin/edgevln is not an aarch64 program" >&2; exit 1; }
built=$(now)
echo "== aarch64 build: $((built - start)) s"

# One suite at a time: ggml's threads spin at barriers, which emulation makes costly under load.
# GoogleTest reads its filter from the environment, so ctest runs every suite through the
# emulator (CMAKE_CROSSCOMPILING_EMULATOR) with it.
(cd "$arm" && GTEST_FILTER="$filter" ctest --output-on-failure \
   -R "^($(IFS='|'; echo "${suites[*]}"))\$")
tested=$(now)
echo "== aarch64 suites under qemu-aarch64: $((tested - built)) s"

rm -rf "$work"
mkdir -p "$work/x86" "$work/arm"
run_args=(run --model "$model/llm.gguf" --vision "$model/vision.gguf" --frames data/bench-episode --threads 1)
"$x86/bin/edgevln" "${run_args[@]}" --out "$work/x86/bench-episode.jsonl" >/dev/null
"${emulator[@]}" "$arm/bin/edgevln" "${run_args[@]}" --out "$work/arm/bench-episode.jsonl" >/dev/null
replayed=$(now)
echo "== bench episode, both machines: $((replayed - tested)) s"

"$x86/bin/edgevln" episodes --split val_unseen --seed 0 --out "$work/val_unseen.json.gz" >/dev/null
eval_args=(eval --episodes "$work/val_unseen.json.gz" --agent driver --model "$model/llm.gguf"
           --vision "$model/vision.gguf" --limit "$episodes" --threads 1)
"$x86/bin/edgevln" "${eval_args[@]}" --out "$work/x86/eval" >/dev/null
"${emulator[@]}" "$arm/bin/edgevln" "${eval_args[@]}" --out "$work/arm/eval" >/dev/null
evaluated=$(now)
echo "== $episodes val_unseen episodes, both machines: $((evaluated - replayed)) s"

python3 tests/arm/compare_runs.py "$work/x86" "$work/arm"
echo "== arm-check took $(( $(now) - start )) s"
