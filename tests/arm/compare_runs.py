#!/usr/bin/env python3
"""Compares the shipped model's behaviour on two machines (scripts/arm-check.sh).

Each of X86_DIR and ARM_DIR holds bench-episode.jsonl (`edgevln run --out`: one line per step
with its action and, for a model call, its decision margin) and, optionally, eval/results.jsonl
(`edgevln eval`: one line per episode with its action string) with eval/steps/<id>.jsonl
(`eval --steps`: the episode's steps as `run --out` writes them). bench/gpu-check.sh uses it
for the GPU backend against the CPU one.

Exit status 1 when the bench episode's actions differ or a decision margin there moves by more
than --margin-bound (0.1 logits: about three times the largest difference measured between x86 and
emulated aarch64, docs/results.md). The procedural episodes are reported, not gated: an
episode's closest decision can sit below that bound, and one differing action changes every
later frame. Prints the figures and exits 1
when an action differs; the margins are reported, and where actions part the margin of the
decision where they first part is shown (a small margin is where the two machines' float
rounding may pick different tokens).
"""
import argparse
import json
import sys
from pathlib import Path

NAMES = ["x86", "aarch64"]
ONLY_COMMON = False


def read_lines(path):
    try:
        with open(path) as f:
            return [json.loads(line) for line in f if line.strip()]
    except (OSError, json.JSONDecodeError) as e:
        sys.exit(f"compare_runs.py: {path}: {e}")


def compare_replay(x86, arm, margin_bound):
    a = read_lines(x86 / "bench-episode.jsonl")
    b = read_lines(arm / "bench-episode.jsonl")
    if len(a) != len(b):
        print(f"bench episode: {len(a)} steps on {NAMES[0]}, {len(b)} on {NAMES[1]}")
        return False
    margins = []
    first_parting = None
    for sa, sb in zip(a, b):
        ma, mb = sa.get("decision_margin"), sb.get("decision_margin")
        if ma is not None and mb is not None:
            margins.append((abs(ma - mb), sa["step"], ma, mb))
        if sa["action"] != sb["action"] and first_parting is None:
            first_parting = (sa["step"], sa["action"], sb["action"], ma, mb)
    same = sum(sa["action"] == sb["action"] for sa, sb in zip(a, b))
    calls = sum(1 for s in a if s.get("generated"))
    print(f"bench episode: actions equal on {same} of {len(a)} steps ({calls} model calls)")
    if margins:
        worst = max(margins)
        smallest = min(margins, key=lambda m: min(m[2], m[3]))
        print(f"  decision margins: largest difference {worst[0]:.3g} (step {worst[1]}: "
              f"{worst[2]:.6g} vs {worst[3]:.6g}); smallest margin {min(smallest[2], smallest[3]):.4g}"
              f" (step {smallest[1]})")
    if first_parting:
        step, xa, xb, ma, mb = first_parting
        print(f"  first parting at step {step}: action {xa} vs {xb}, margins {ma} vs {mb}")
    within = not margins or max(margins)[0] <= margin_bound
    if not within:
        print(f"  a margin moved by more than the bound {margin_bound}")
    return same == len(a) and within


def read_steps(x86, arm, episode):
    """(step, margin, margin) of each model call both machines logged for the episode, in step
    order, while their calls coincide; [] without both steps files."""
    paths = [d / "eval" / "steps" / f"{episode}.jsonl" for d in (x86, arm)]
    if not all(p.exists() for p in paths):
        return []
    logs = [[s for s in read_lines(p) if s.get("generated")] for p in paths]
    calls = []
    for sa, sb in zip(*logs):
        if sa["step"] != sb["step"]:
            break
        ma, mb = sa.get("decision_margin"), sb.get("decision_margin")
        if ma is not None and mb is not None:
            calls.append((sa["step"], ma, mb))
    return calls


def compare_eval(x86, arm):
    def by_id(path):
        return {r["episode_id"]: r for r in read_lines(path)}
    a = by_id(x86 / "eval" / "results.jsonl")
    b = by_id(arm / "eval" / "results.jsonl")
    if ONLY_COMMON:
        a = {i: a[i] for i in a if i in b}
        b = {i: b[i] for i in b if i in a}
    if a.keys() != b.keys():
        print(f"episodes: {NAMES[0]} ran {sorted(a)}, {NAMES[1]} ran {sorted(b)}")
        return False
    parted = [i for i in a if a[i]["actions"] != b[i]["actions"]]
    print(f"val_unseen episodes: actions equal on {len(a) - len(parted)} of {len(a)}")
    margin_moves = []
    for i in sorted(a):
        xa, xb = a[i]["actions"], b[i]["actions"]
        at = next((k for k in range(min(len(xa), len(xb))) if xa[k] != xb[k]), min(len(xa), len(xb)))
        before = [call for call in read_steps(x86, arm, i) if call[0] <= at]
        margin_moves += [(abs(ma - mb), i, step) for step, ma, mb in before]
        if i not in parted:
            continue
        line = f"  episode {i}: first differs at step {at} ({len(xa)} vs {len(xb)} steps)"
        # The call whose chunk holds the parting action: the last one at or before that step
        # (both machines made the same calls up to there).
        if before:
            step, ma, mb = before[-1]
            line += f"; its call at step {step} had margins {ma:.4g} vs {mb:.4g}"
        print(line)
    if margin_moves:
        worst = max(margin_moves)
        print(f"  decision margins of the {len(margin_moves)} calls up to each episode's parting:"
              f" largest difference {worst[0]:.3g} (episode {worst[1]}, step {worst[2]})")
    # The same actions give the same positions; the metrics then agree to the last bits of
    # their float sums (libm and fused multiply-adds differ between the machines).
    metrics = ["success", "spl", "ndtw", "ne", "tl"]
    def close(x, y):
        return x == y or abs(x - y) <= 1e-9 * max(abs(x), abs(y))
    differ = [i for i in a if i not in parted
              and not all(close(a[i][m], b[i][m]) for m in metrics)]
    print(f"  metrics (success, SPL, nDTW, NE, TL) within 1e-9 on {len(a) - len(parted) - len(differ)}"
          f" of the {len(a) - len(parted)} episodes with equal actions")
    return not parted and not differ


def main():
    parser = argparse.ArgumentParser(description="Compare two machines' runs of the same model.")
    parser.add_argument("reference", type=Path)
    parser.add_argument("other", type=Path)
    parser.add_argument("--names", default="x86,aarch64", help="the two machines, for the report")
    parser.add_argument("--common-episodes", action="store_true",
                        help="compare the episodes both runs finished (one was stopped early)")
    parser.add_argument("--margin-bound", type=float, default=0.1,
                        help="largest allowed change of a bench-episode decision margin (logits)")
    args = parser.parse_args()
    NAMES[:] = args.names.split(",", 1)
    global ONLY_COMMON
    ONLY_COMMON = args.common_episodes
    x86, arm = args.reference, args.other
    ok = compare_replay(x86, arm, args.margin_bound)
    if (x86 / "eval").exists() or (arm / "eval").exists():
        compare_eval(x86, arm)
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
