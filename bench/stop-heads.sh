#!/usr/bin/env bash
# Table I(b) on the procedural benchmark (not a test): the stop heads of one backbone, trained
# on its train-split collections, their trigger tuned on val_seen, reported on val_unseen by
# replay (exact: docs/stop-heads.md, "Replay"), with the no-head row and the upper bound of
# tuning on val_unseen itself.
#
#   bench/stop-heads.sh EDGEVLN BACKBONE COLLECTIONS OUT [THREADS=1]
#
# COLLECTIONS holds the backbone's `edgevln stop-head collect` directories train-own,
# train-expert, val_seen-own and val_unseen-own. Step 1 trains LATTE from each rollout recipe
# (the paper's successful own rollouts, all own rollouts, expert-driven rollouts, and all own
# plus expert); the recipe whose tuned head scores the best SR on val_seen trains the other six
# candidates (step 2). Every head is tuned on val_seen, replayed on val_unseen and compared with
# the no-head run. Last, `edgevln bench` replays the shipped episode on the backbone (the
# llm.gguf and vision.gguf in BACKBONE) once per head kind, seeded at its widths, beside the
# no-head run: each kind's time per decision and its share of the decision. Resumable: a rerun
# continues every step where it stopped. Writes OUT/table.md (bench/stop-heads-table.py) and,
# per head, OUT/heads/NAME and OUT/replay/NAME.
set -euo pipefail
usage="usage: bench/stop-heads.sh EDGEVLN BACKBONE COLLECTIONS OUT [THREADS]"
tool=${1:?$usage}
backbone=${2:?$usage}
col=${3:?$usage}
out=${4:?$usage}
threads=${5:-1}
root=$(cd "$(dirname "$0")/.." && pwd)
for c in train-own train-expert val_seen-own val_unseen-own; do
  [ -d "$col/$c" ] || { echo "stop-heads: $col/$c: missing collection; $usage" >&2; exit 2; }
done
for f in llm.gguf vision.gguf; do
  [ -f "$backbone/$f" ] || { echo "stop-heads: $backbone/$f: missing backbone file; $usage" >&2; exit 2; }
done
mkdir -p "$out/heads" "$out/replay"

# NAME KIND ROLLOUTS COLLECTIONS... [-- TRAIN FLAGS...]
train() {
  local name=$1 kind=$2 rollouts=$3; shift 3
  local args=()
  while [ "$#" -gt 0 ] && [ "$1" != "--" ]; do args+=(--collection "$col/$1"); shift; done
  [ "$#" -gt 0 ] && shift
  echo "stop-heads: training $name" >&2
  "$tool" stop-head train "${args[@]}" --kind "$kind" --rollouts "$rollouts" --threads "$threads" \
    --out "$out/heads/$name" "$@" >"$out/heads/$name.train.txt" 2>"$out/heads/$name.train.log"
}

# NAME: tune on val_seen (written into the head), replay and compare on val_unseen, and the
# upper bound (the trigger tuned on val_unseen itself, not written).
score() {
  local name=$1 dir=$out/heads/$1 head=$out/heads/$1/head.gguf
  "$tool" inspect "$head" >"$dir/inspect.txt"
  "$tool" stop-head tune --head "$head" --collection "$col/val_seen-own" \
    --table "$dir/tune-val_seen.csv" >"$dir/tune-val_seen.txt"
  "$tool" stop-head replay --head "$head" --collection "$col/val_unseen-own" \
    --out "$out/replay/$name" --ranks "$out/replay/$name.ranks.jsonl" >"$out/replay/$name.txt"
  "$tool" compare "$out/replay/$name" "$out/replay/no-head" >"$out/replay/$name.compare.txt"
  "$tool" stop-head tune --head "$head" --collection "$col/val_unseen-own" --report-only \
    --table "$dir/tune-val_unseen.csv" >"$dir/tune-val_unseen.txt"
  read -r t m s < <(sed -n 's/^chosen (not written): threshold \([0-9.]*\) margin \([0-9.]*\) min_steps \([0-9]*\)$/\1 \2 \3/p' \
    "$dir/tune-val_unseen.txt")
  "$tool" stop-head replay --head "$head" --collection "$col/val_unseen-own" \
    --stop-threshold "$t" --stop-margin "$m" --stop-min-steps "$s" \
    --out "$out/replay/$name-upper" >"$out/replay/$name-upper.txt"
  "$tool" compare "$out/replay/$name-upper" "$out/replay/no-head" >"$out/replay/$name-upper.compare.txt"
}

"$tool" stop-head replay --collection "$col/val_unseen-own" --out "$out/replay/no-head" \
  >"$out/replay/no-head.txt"

# Step 1: which rollouts train the better LATTE (judged on val_seen, never on val_unseen). A
# recipe with too few episodes (a backbone with few successes) is reported and skipped.
recipes=()
for recipe in successful all expert all+expert; do
  case $recipe in
    successful) set -- successful train-own ;;
    all) set -- all train-own ;;
    expert) set -- all train-expert ;;
    all+expert) set -- all train-own train-expert ;;
  esac
  if train "latte-$recipe" latte "$@"; then
    recipes+=("$recipe")
  else
    echo "stop-heads: latte-$recipe: not trained: $(tail -1 "$out/heads/latte-$recipe.train.log")" >&2
    rm -rf "$out/heads/latte-$recipe"
  fi
done
best="" best_sr=-1
for recipe in "${recipes[@]}"; do
  score "latte-$recipe"
  sr=$(sed -n 's/^\* .* SR *\([0-9.]*\) .*/\1/p' "$out/heads/latte-$recipe/tune-val_seen.txt")
  echo "stop-heads: latte-$recipe: tuned SR on val_seen $sr" >&2
  if awk -v a="$sr" -v b="$best_sr" 'BEGIN { exit !(a > b) }'; then best=$recipe best_sr=$sr; fi
done
echo "stop-heads: recipe $best" >&2
echo "$best" >"$out/recipe.txt"

# Step 2: the other candidates from that recipe.
case $best in
  successful) rollouts=successful sets=(train-own) ;;
  all) rollouts=all sets=(train-own) ;;
  expert) rollouts=all sets=(train-expert) ;;
  all+expert) rollouts=all sets=(train-own train-expert) ;;
esac
taps=$(python3 -c "import json,sys; print(' '.join(map(str, json.load(open(sys.argv[1]))['tap_layers'])))" \
  "$col/train-own/collection.json")
shallow=${taps%% *} deep=${taps##* }
train mlp-vision mlp-vision "$rollouts" "${sets[@]}"
train mlp-vision-asym mlp-vision "$rollouts" "${sets[@]}" -- --loss asymmetric-mse
train mlp-concat mlp-concat "$rollouts" "${sets[@]}"
train mlp-film mlp-film "$rollouts" "${sets[@]}"
train "mlp-hidden-l$shallow" mlp-hidden "$rollouts" "${sets[@]}" -- --tap-layer "$shallow"
train "mlp-hidden-l$deep" mlp-hidden "$rollouts" "${sets[@]}" -- --tap-layer "$deep"
for name in mlp-vision mlp-vision-asym mlp-concat mlp-film "mlp-hidden-l$shallow" "mlp-hidden-l$deep"; do
  score "$name"
done
# The heads' cost: every kind against no head in one run (the asymmetric loss and the tap layer
# do not change a kind's work).
[ -f "$out/cost/bench.json" ] || "$tool" bench --model "$backbone/llm.gguf" --vision "$backbone/vision.gguf" \
  --stop-head off,mlp-vision,mlp-concat,mlp-film,mlp-hidden,latte --repeats 3 --threads "$threads" \
  --out "$out/cost" >"$out/cost.txt"
python3 "$root/bench/stop-heads-table.py" "$out" >"$out/table.md"
cat "$out/table.md"
