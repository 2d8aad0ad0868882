#!/usr/bin/env bash
# Do the fast and pipelined strategies take the faithful strategy's actions on the mid-size
# backbone (StreamVLN-8B widths, 4+4 layers, IQ4_NL FFN)? The first FRAMES frames (default 48:
# a window start with memory at step 32) of COUNT (default 20) procedural val_unseen episodes,
# recorded with the expert at the bench episode's 160x120, each replayed through the
# strategies by bench-driver-strategies with no action period (the pipelined worker then races
# the calls, the hardest case for it), redo guard calibrated.
# Each episode's output is kept in OUT/same-actions/episode-N.log; delete the logs to measure
# again. Usage: bench/same-actions.sh [BUILD_DIR [COUNT [FRAMES [STRATEGIES]]]]
set -euo pipefail
build="${1:-build}"
count="${2:-20}"
frames="${3:-48}"
strategies="${4:-faithful,fast,pipelined}"
work="${EDGEVLN_BENCH_DIR:-out/bench}"
bin="$build/bin"
mkdir -p "$work/same-actions"
"$bin/edgevln" synth --preset streamvln-8b --llm-layers 4 --vision-layers 4 --ffn-type iq4_nl \
  --out "$work/mid" >/dev/null
episodes="$work/same-actions/episodes.json.gz"
"$bin/edgevln" episodes --split val_unseen --count "$count" --seed 0 --out "$episodes" >/dev/null
same=0
for id in $(seq 1 "$count"); do
  dir="$work/same-actions/episode-$id"
  [ -f "$dir/meta.json" ] || "$bin/edgevln" record --episodes "$episodes" --episode-id "$id" \
    --max-frames "$frames" --width 160 --height 120 --out "$dir" >/dev/null
  echo "== episode $id"
  # A log that ends in a verdict is kept: an interrupted run goes on where it stopped.
  log="$dir.log"
  if ! grep -q "^same actions:" "$log" 2>/dev/null; then
    "$bin/bench-driver-strategies" "$work/mid/llm.gguf" "$work/mid/vision.gguf" "$dir" 3 1 \
      --action-period-ms 0 --strategies "$strategies" >"$log.partial" || true
    mv "$log.partial" "$log"
  fi
  cat "$log"
  if grep -q "^same actions: yes" "$log"; then same=$((same + 1)); fi
done
echo "episodes with the same actions in every strategy: $same of $count"
