#!/usr/bin/env bash
# Runs one GoogleTest suite under an emulator test by test, each with a time bound, so that a
# suite too slow to finish under emulation still reports every test that does: one line per test
# (PASS, FAIL or UNFINISHED with its seconds), then the counts. Exit status 1 when a test failed;
# a test stopped at the bound is reported, not failed (scripts/arm-check.sh --test-timeout).
# Usage: scripts/emulated-suite.sh SECONDS SUITE_BINARY [EMULATOR...]
# GTEST_FILTER in the environment narrows the tests listed.
set -euo pipefail
if (($# < 2)); then
  echo "usage: $0 SECONDS SUITE_BINARY [EMULATOR...]" >&2
  exit 2
fi
bound="$1"
suite="$2"
shift 2
emulator=("$@")
name="$(basename "$suite")"

# --gtest_list_tests prints "Suite." lines, then the suite's tests indented (a parameterised
# one followed by "  # GetParam() = ...").
tests=()
while IFS= read -r line; do
  if [[ $line != " "* ]]; then
    group="${line%%#*}"
    group="${group// /}"
  else
    test="${line%%#*}"
    test="${test// /}"
    tests+=("$group$test")
  fi
done < <("${emulator[@]}" "$suite" --gtest_list_tests)

log="$(mktemp)"
trap 'rm -f "$log"' EXIT
passed=0 failed=0 unfinished=0
for test in "${tests[@]}"; do
  start=$(date +%s)
  status=0
  GTEST_FILTER="$test" timeout --kill-after=10 "$bound" "${emulator[@]}" "$suite" \
    >"$log" 2>&1 || status=$?
  took=$(($(date +%s) - start))
  if ((status == 0)); then
    echo "PASS $name $test ${took}s"
    passed=$((passed + 1))
  elif ((status == 124 || status == 137)); then  # timeout's TERM, then its KILL
    echo "UNFINISHED $name $test: stopped at the ${bound}s bound"
    unfinished=$((unfinished + 1))
  else
    echo "FAIL $name $test (exit $status, ${took}s):"
    tail -20 "$log" | sed 's/^/  /'
    failed=$((failed + 1))
  fi
done
echo "== $name: ${#tests[@]} tests: $passed passed, $failed failed, $unfinished unfinished at ${bound}s"
((failed == 0))
