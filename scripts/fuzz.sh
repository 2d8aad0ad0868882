#!/usr/bin/env bash
# Runs the libFuzzer targets of an EDGEVLN_FUZZ=ON build (tests/fuzz) for SECONDS each, under
# the ASan+UBSan they were built with: `make fuzz` (docs/building.md, "Fuzzing").
#   scripts/fuzz.sh BUILD_DIR SECONDS [TARGET...]    (TARGET: gguf, request, ...; default all)
# Each target starts from a scratch copy of tests/fuzz/corpus/<target>, so what it adds to its
# corpus does not touch the checkout. Crash, leak, timeout and out-of-memory inputs go to
# BUILD_DIR/fuzz-run/artifacts/<target>/, the log to BUILD_DIR/fuzz-run/<target>.log. Prints
# each target's executions and fails when any target found something.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
if (($# < 2)); then
  echo "usage: scripts/fuzz.sh BUILD_DIR SECONDS [TARGET...]" >&2
  exit 2
fi
build="$(cd "$1" && pwd)"
seconds="$2"
shift 2
if [[ ! "$seconds" =~ ^[1-9][0-9]*$ ]]; then
  echo "fuzz.sh: SECONDS is '$seconds', expected a whole number > 0" >&2
  exit 2
fi
targets=("$@")
if ((${#targets[@]} == 0)); then
  for dir in "$root"/tests/fuzz/corpus/*/; do targets+=("$(basename "$dir")"); done
fi

run="$build/fuzz-run"
rm -rf "$run"
mkdir -p "$run/tmp"
failed=()
for target in "${targets[@]}"; do
  binary="$build/fuzz/fuzz-$target"
  seeds="$root/tests/fuzz/corpus/$target"
  if [[ ! -x "$binary" || ! -d "$seeds" ]]; then
    echo "fuzz.sh: no target '$target' (expected $binary and $seeds)" >&2
    exit 2
  fi
  corpus="$run/corpus/$target"
  artifacts="$run/artifacts/$target"
  log="$run/$target.log"
  mkdir -p "$corpus" "$artifacts"
  cp -r "$seeds/." "$corpus/"
  dict=()
  case "$target" in
    gguf | stop-head | checkpoint | image) ;;
    *) dict=(-dict="$root/tests/fuzz/json.dict") ;;
  esac
  status=0
  # UBSan must stop at its first report for libFuzzer to see it as a crash; TMPDIR keeps the
  # targets' scratch files inside the run folder.
  TMPDIR="$run/tmp" UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    "$binary" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
    "${dict[@]}" -artifact_prefix="$artifacts/" "$corpus" >"$log" 2>&1 || status=$?
  executions="$(awk '/^stat::number_of_executed_units:/ {print $2}' "$log" | tail -n 1)"
  inputs="$(find "$corpus" -type f | wc -l)"
  if ((status == 0)); then
    printf 'fuzz-%-16s %10s executions in %ss, corpus %s inputs\n' "$target" \
      "${executions:-?}" "$seconds" "$inputs"
  else
    printf 'fuzz-%-16s FAILED (exit %s) after %s executions; input: %s\n' "$target" "$status" \
      "${executions:-?}" "$(ls "$artifacts" | head -n 1)"
    grep -E '^(==[0-9]+==ERROR|SUMMARY|.*runtime error:)' "$log" | head -n 5 || true
    failed+=("$target")
  fi
done

if ((${#failed[@]})); then
  echo "fuzz.sh: ${#failed[@]} target(s) failed: ${failed[*]}; inputs in $run/artifacts, logs in $run" >&2
  echo "  a crash becomes a regression input: fix the reader, then copy the input to" >&2
  echo "  tests/fuzz/corpus/<target>/regression-<what-it-was> (docs/building.md, \"Fuzzing\")" >&2
  exit 1
fi
rm -rf "$run/tmp"
echo "fuzz.sh: ${#targets[@]} targets, ${seconds}s each: no crash, leak or timeout"
