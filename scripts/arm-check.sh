#!/usr/bin/env bash
# The Jetson's CPU under emulation: cross-compiles EdgeVLN and llama.cpp for aarch64
# (cmake/toolchains/aarch64-linux-gnu.cmake), runs the numeric suites under qemu-aarch64, then
# drives the shipped model (one thread on both machines: the flash-attention split depends on the
# thread count, docs/results.md) over the bench episode and over procedural val_unseen episodes on
# this machine and under emulation, and compares actions and decision margins
# (tests/arm/compare_runs.py: it fails on the bench episode's actions or a margin moved past
# its bound, and reports the episodes with the margins where they part, from `eval --steps`).
# Usage: scripts/arm-check.sh [--quick] [--test-timeout S] [X86_BUILD] [ARM_BUILD]
# Under emulation an episode of the shipped model takes about 40x its native time, and the
# driver suite's longest tests over 10 minutes each (docs/results.md, "Other machines").
# --quick runs the model, pruning and vision suites, the bench episode's replay (the whole
# driver with the restricted head) and 1 episode; the full check runs all five suites and 20
# episodes. --test-timeout S runs each test of the suites alone under the emulator with a bound
# of S seconds (scripts/emulated-suite.sh): a test past the bound is reported unfinished, not
# failed.
# Environment: EDGEVLN_ARM_EPISODES (default 20, --quick 1), EDGEVLN_ARM_WORK (default
# ARM_BUILD/arm-check).
set -euo pipefail
cd "$(dirname "$0")/.."
quick=0
test_timeout=0
while [[ "${1:-}" == --* ]]; do
  case "$1" in
    --quick) quick=1 ;;
    --test-timeout) test_timeout="${2:?--test-timeout: expected seconds}"; shift ;;
    *) echo "arm-check.sh: unknown option $1 (expected --quick or --test-timeout S)" >&2; exit 2 ;;
  esac
  shift
done
x86="${1:-build}"
arm="${2:-build-arm}"
episodes="${EDGEVLN_ARM_EPISODES:-$((quick ? 1 : 20))}"
suites=(model_tests vision_tests llm_tests driver_tests prune_tests)
((quick)) && suites=(model_tests prune_tests vision_tests)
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
# ctest runs every suite through the emulator (CMAKE_CROSSCOMPILING_EMULATOR).
if ((test_timeout > 0)); then
  # What ctest would give the suites: their scratch directory, and the Pillow fixtures the
  # vision suite reads (made natively, as ctest's resize_fixtures setup makes them).
  export EDGEVLN_TEST_TMP="$(cd "$arm" && pwd)/test-tmp"
  /usr/bin/python3 tests/parity/resize_fixtures.py "$EDGEVLN_TEST_TMP/resize-fixtures" >/dev/null
  for suite in "${suites[@]}"; do
    scripts/emulated-suite.sh "$test_timeout" \
      "$(find "$arm/tests" -name "$suite" -type f | head -1)" "${emulator[@]}"
  done
else
  (cd "$arm" && ctest --output-on-failure \
     -R "^($(IFS='|'; echo "${suites[*]}"))\$")
fi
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
           --vision "$model/vision.gguf" --limit "$episodes" --threads 1 --steps)
"$x86/bin/edgevln" "${eval_args[@]}" --out "$work/x86/eval" >/dev/null
"${emulator[@]}" "$arm/bin/edgevln" "${eval_args[@]}" --out "$work/arm/eval" >/dev/null
evaluated=$(now)
echo "== $episodes val_unseen episodes, both machines: $((evaluated - replayed)) s"

python3 tests/arm/compare_runs.py "$work/x86" "$work/arm"
echo "== arm-check took $(( $(now) - start )) s"
