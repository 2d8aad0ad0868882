#!/usr/bin/env python3
"""Action statistics of an evaluation's results.jsonl (`edgevln eval` / `edgevln demo`).

Prints the action distribution, the single turns (a ← or → between two ↑: the expert's
zigzag), the entropy of the next action given the previous k actions
(k = 0..3, plug-in estimates from n-gram counts over the episodes' `actions` strings), and how
often the first turn goes the way the instruction's first "left"/"right" says (episodes whose
instruction has such a word before any "around", and whose first non-forward action is a turn),
and the closed-loop behaviour: collisions per episode, how many episodes called STOP and after
how many steps, and the mean walked distance (TL).

    bench/action-stats.py RESULTS.jsonl
"""
import collections
import json
import math
import re
import sys

NAMES = {"0": "STOP", "1": "forward", "2": "left", "3": "right"}


def conditional_entropy(sequences, k):
    context, full = collections.Counter(), collections.Counter()
    for s in sequences:
        for i in range(k, len(s)):
            full[s[i - k:i + 1]] += 1
            context[s[i - k:i]] += 1
    n = sum(full.values())
    return -sum(c / n * math.log(c / context[g[:-1]]) for g, c in full.items())


def first_turn_agreement(rows):
    agree = counted = 0
    for r in rows:
        word = re.search(r"\b(left|right|around)\b", r["episode_instruction"].lower())
        turns = r["actions"].lstrip("1")
        if not word or word.group(1) == "around" or not turns or turns[0] not in "23":
            continue
        counted += 1
        agree += (word.group(1) == "left") == (turns[0] == "2")
    return agree, counted


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    try:
        with open(sys.argv[1]) as f:
            rows = [json.loads(line) for line in f if line.strip()]
    except (OSError, json.JSONDecodeError) as e:
        sys.exit(f"{sys.argv[1]}: {e}")
    if not rows or any("actions" not in r or "episode_instruction" not in r for r in rows):
        sys.exit(f"{sys.argv[1]}: expected result lines with 'actions' and 'episode_instruction'")
    sequences = [r["actions"] for r in rows]
    counts = collections.Counter("".join(sequences))
    total = sum(counts.values())
    print(f"{len(rows)} episodes, {total} actions, {total / len(rows):.1f} per episode")
    print("  ".join(f"{NAMES.get(a, a)} {100 * c / total:.1f} %" for a, c in sorted(counts.items())))
    single = sum(len(re.findall(r"(?<=1)[23](?=1)", s)) for s in sequences)
    print(f"single turns between two forward steps: {single}")
    print("entropy of the next action given k previous (nats): " +
          "  ".join(f"k={k} {conditional_entropy(sequences, k):.3f}" for k in range(4)))
    agree, counted = first_turn_agreement(rows)
    print(f"first turn as the instruction's first left/right: {agree} of {counted}")
    stopped = [r["steps"] for r in rows if r.get("stop_called")]
    after = f" (after {sum(stopped) / len(stopped):.1f} steps)" if stopped else ""
    print(f"collisions per episode: {sum(r.get('collisions', 0) for r in rows) / len(rows):.1f}  "
          f"STOP called in {len(stopped)} of {len(rows)}{after}  "
          f"TL {sum(r.get('tl', 0.0) for r in rows) / len(rows):.2f} m")


if __name__ == "__main__":
    main()
