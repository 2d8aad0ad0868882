#!/usr/bin/env bash
# `make demo`'s report, and a report over several runs, opened in Debian's headless Chromium
# with the network off (check-report.mjs): no console error, figures equal to the runs' files,
# a half-written and an empty run said to be so, sorting, filtering, the map lightbox, and a
# screenshot that is not blank.
#   tests/report/browser-test.sh EDGEVLN SOURCE_DIR SCRATCH
set -euo pipefail
edgevln="$(realpath "$1")" source_dir="$(realpath "$2")" scratch="$3"
check="$source_dir/tests/report/check-report.mjs"
if [[ ! -d "$source_dir/tests/report/node_modules/playwright-core" ]]; then
  echo "FAIL: tests/report/node_modules has no playwright-core (scripts/install-deps.sh installs it)" >&2
  exit 1
fi
if [[ ! -x "${CHROMIUM:-/usr/bin/chromium}" ]]; then
  echo "FAIL: no Chromium at ${CHROMIUM:-/usr/bin/chromium} (scripts/install-deps.sh installs it)" >&2
  exit 1
fi
rm -rf "$scratch"
mkdir -p "$scratch"
cd "$scratch"

# The demo writes its report and names it.
"$edgevln" demo --episodes 3 --out demo --threads 1 >demo.txt 2>&1
demo_run=demo/val_unseen-first-3
grep -q "^report: $demo_run/report.html" demo.txt || { cat demo.txt >&2; exit 1; }
node "$check" "$demo_run/report.html" demo.png "$demo_run"

# Several runs: the demo's, the expert's, a half-written one and an empty one.
"$edgevln" eval --episodes demo/val_unseen.json.gz --agent expert --limit 5 --maps --out expert \
  >/dev/null 2>&1
mkdir half empty
cp expert/run.json half/ && cp expert/run.json empty/
head -n 2 expert/results.jsonl >half/results.jsonl
head -c 40 <(sed -n 3p expert/results.jsonl) >>half/results.jsonl
"$edgevln" report "$demo_run" expert half empty --out runs.html 2>report.txt
grep -q "half-written: 2 of 5" report.txt
node "$check" runs.html runs.png "$demo_run" expert half empty
echo "PASS"
