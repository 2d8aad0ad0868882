#!/usr/bin/env python3
"""Table I(b) rows from a bench/stop-heads.sh output directory (standard library only).

    bench/stop-heads-table.py OUT

Per head: its tuned trigger (on val_seen), SR/OSR/SPL/NE on val_unseen by replay, episodes it
corrected and broke against no head with the exact McNemar p (from `edgevln compare`), the
same for the upper bound (trigger tuned on val_unseen itself), the head's trained parameters in
MB as F32 (from `edgevln inspect`), and its kind's time per decision and share of the decision
(from `edgevln bench` in OUT/cost: the kind beside no head on the shipped episode).
"""
import json
import os
import re
import sys


def summary(path):
    with open(os.path.join(path, "summary.json")) as f:
        return json.load(f)


def compare(path):
    text = open(path).read()
    m = re.search(r"corrected (\d+) episodes, broke (\d+) \(p = ([0-9.e+-]+)\)", text)
    return (int(m.group(1)), int(m.group(2)), float(m.group(3))) if m else (0, 0, 1.0)


def chosen(path):
    for line in open(path):
        if line.startswith("*"):
            m = re.search(r"threshold ([0-9.]+)\s+margin ([0-9.]+)\s+min_steps (\d+)\s+SR\s+([0-9.]+)", line)
            return m.groups()
    return ("?", "?", "?", "?")


def kind_of(inspect_text):
    return re.search(r"^  kind: (\S+)", inspect_text, re.M).group(1)


def costs(out):
    """Per kind: the head's ms per decision and its share of that decision, from bench.json."""
    path = os.path.join(out, "cost", "bench.json")
    if not os.path.exists(path):
        return {}
    result = {}
    for config in json.load(open(path))["configs"]:
        generation = config["latency"]["generation"]
        head_ms = generation["phases_ms"]["stop_head"]
        result[config["stop_head"]] = (head_ms, 100.0 * head_ms / generation["total_ms"])
    return result


def row(name, s, c=None):
    cells = [name, "%.2f" % (100 * s["success"]), "%.2f" % (100 * s["os"]),
             "%.2f" % (100 * s["spl"]), "%.2f" % s["ne"]]
    if c:
        cells += ["%d / %d" % (c[0], c[1]), "%.2g" % c[2]]
    else:
        cells += ["", ""]
    return cells


def main():
    out = sys.argv[1]
    heads = sorted(os.listdir(os.path.join(out, "heads")))
    heads = [h for h in heads if os.path.isdir(os.path.join(out, "heads", h))]
    print("| head | trigger (tuned on val_seen) | val_seen SR | SR | OSR | SPL | NE | corrected / broken | p "
          "| upper bound SR | upper corrected / broken | upper p | trained MB | ms / decision | % of decision |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    cost = costs(out)
    base = summary(os.path.join(out, "replay", "no-head"))
    cells = row("no head", base)
    print("| " + " | ".join([cells[0], "", ""] + cells[1:] + ["", "", "", "", "", ""]) + " |")
    for h in heads:
        replay = os.path.join(out, "replay", h)
        if not os.path.exists(os.path.join(replay, "summary.json")):
            continue
        threshold, margin, min_steps, val_sr = chosen(os.path.join(out, "heads", h, "tune-val_seen.txt"))
        cells = row(h, summary(replay), compare(replay + ".compare.txt"))
        upper = summary(replay + "-upper")
        uc = compare(replay + "-upper.compare.txt")
        inspect_text = open(os.path.join(out, "heads", h, "inspect.txt")).read()
        size = float(re.search(r"parameters: \d+ trained \(([0-9.]+) MB as F32\)", inspect_text).group(1))
        head_ms, share = cost.get(kind_of(inspect_text), (None, None))
        print("| " + " | ".join([cells[0], "%s / %s / %s" % (threshold, margin, min_steps), val_sr] + cells[1:] +
                                 ["%.2f" % (100 * upper["success"]), "%d / %d" % uc[:2], "%.2g" % uc[2],
                                  "%.2f" % size,
                                  "" if head_ms is None else "%.3f" % head_ms,
                                  "" if share is None else "%.2f" % share]) + " |")


if __name__ == "__main__":
    main()
