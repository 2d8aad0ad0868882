#!/usr/bin/env python3
"""What a stop head's ranks say on a split (standard library only): the rank traces of the
episodes it corrected and broke, and how the ranks separate the label's positives.

    bench/stop-head-traces.py RANKS.jsonl [TRACES]

RANKS.jsonl is `edgevln stop-head replay --ranks`. Prints:
- the label: decisions with a target above 0, episodes with one, and how many episodes pass
  within 3 m of the goal at a decision (the most a perfect head could correct);
- separation: the mean rank by distance band, the ROC AUC of the rank for "target > 0" and
  for "within 3 m" (0.5 = chance);
- where the trigger fired: the distance at the firing decision (within 3 m or not);
- TRACES (default 3) corrected and broken episodes: per decision the distance, target and rank.
"""
import json
import sys


def auc(scores_pos, scores_neg):
    """Probability that a positive outranks a negative (ties count half)."""
    if not scores_pos or not scores_neg:
        return float("nan")
    merged = sorted([(s, 1) for s in scores_pos] + [(s, 0) for s in scores_neg])
    rank_sum, i = 0.0, 0
    while i < len(merged):
        j = i
        while j < len(merged) and merged[j][0] == merged[i][0]:
            j += 1
        mid = (i + j + 1) / 2.0  # 1-based mean rank of the tie group
        rank_sum += mid * sum(1 for k in range(i, j) if merged[k][1] == 1)
        i = j
    n_pos, n_neg = len(scores_pos), len(scores_neg)
    return (rank_sum - n_pos * (n_pos + 1) / 2.0) / (n_pos * n_neg)


def main():
    path = sys.argv[1]
    traces = int(sys.argv[2]) if len(sys.argv) > 2 else 3
    episodes = [json.loads(line) for line in open(path)]
    ranks, targets, dists = [], [], []
    for e in episodes:
        ranks += e["ranks"]
        targets += e["targets"]
        dists += e["distances"]
    n = len(ranks)
    positive = [r for r, t in zip(ranks, targets) if t > 0]
    negative = [r for r, t in zip(ranks, targets) if t <= 0]
    near = [r for r, d in zip(ranks, dists) if d < 3.0]
    far = [r for r, d in zip(ranks, dists) if d >= 3.0]
    with_positive = sum(1 for e in episodes if any(t > 0 for t in e["targets"]))
    within_3 = sum(1 for e in episodes if any(d < 3.0 for d in e["distances"]))
    print("%d episodes, %d decisions" % (len(episodes), n))
    print("label: %d decisions with a target above 0 (%.2f %%), in %d episodes; %d episodes are "
          "within 3 m of the goal at some decision" % (len(positive), 100.0 * len(positive) / n,
                                                       with_positive, within_3))
    print("rank AUC: target > 0 against 0: %.3f; within 3 m against beyond: %.3f"
          % (auc(positive, negative), auc(near, far)))
    bands = [(0, 1), (1, 2), (2, 3), (3, 5), (5, 8), (8, 1e9)]
    line = "mean rank by distance:"
    for lo, hi in bands:
        r = [x for x, d in zip(ranks, dists) if lo <= d < hi]
        if r:
            line += "  %g-%s m %.3f (%d)" % (lo, "" if hi > 1e8 else "%g" % hi, sum(r) / len(r), len(r))
    print(line)
    fired = [e for e in episodes if e["fired_decision"] >= 0]
    fired_near = sum(1 for e in fired if e["distances"][e["fired_decision"]] < 3.0)
    print("the trigger fired in %d episodes, %d of them within 3 m of the goal"
          % (len(fired), fired_near))
    corrected = [e for e in episodes if e["success"] and not e["success_without_head"]]
    broken = [e for e in episodes if not e["success"] and e["success_without_head"]]
    print("corrected %d, broken %d" % (len(corrected), len(broken)))
    for label, group in (("corrected", corrected), ("broken", broken)):
        for e in group[:traces]:
            print("%s episode %d (fired at decision %d):" % (label, e["episode_id"], e["fired_decision"]))
            for k, (d, t, r) in enumerate(zip(e["distances"], e["targets"], e["ranks"])):
                mark = " <- STOP" if k == e["fired_decision"] else ""
                print("  step %4d  d %5.2f m  target %.2f  rank %.3f%s"
                      % (e["decision_steps"][k], d, t, r, mark))


if __name__ == "__main__":
    main()
