"""tests/arm/compare_runs.py on real runs: the shipped model's bench-episode replay and a
2-episode closed-loop evaluation with --steps, written once by the real `edgevln`; the second
machine's copy is then given the differences another machine's rounding makes (a margin moved,
an episode that parts at a call), and the report and exit status must say so."""
import argparse
import json
import shutil
import subprocess
import sys
from pathlib import Path


def check(condition, message):
    if not condition:
        sys.exit("FAIL: " + message)


def lines(path):
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def write_lines(path, rows):
    path.write_text("".join(json.dumps(row) + "\n" for row in rows))


def compare(args, other, *extra):
    result = subprocess.run([sys.executable, args.compare, str(args.work / "x86"), str(other),
                             *extra], capture_output=True, text=True)
    return result.returncode, result.stdout + result.stderr


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--edgevln", required=True)
    parser.add_argument("--compare", required=True)
    parser.add_argument("--frames", required=True)
    parser.add_argument("--model-dir", required=True, type=Path)
    parser.add_argument("--work", required=True, type=Path)
    args = parser.parse_args()
    shutil.rmtree(args.work, ignore_errors=True)
    x86 = args.work / "x86"
    x86.mkdir(parents=True)
    model = ["--model", str(args.model_dir / "llm.gguf"), "--vision",
             str(args.model_dir / "vision.gguf"), "--threads", "1"]

    def edgevln(*command):
        subprocess.run([args.edgevln, *command], check=True, stdout=subprocess.DEVNULL)

    edgevln("run", *model, "--frames", args.frames, "--out", str(x86 / "bench-episode.jsonl"))
    episodes = args.work / "val_unseen.json.gz"
    edgevln("episodes", "--split", "val_unseen", "--count", "2", "--seed", "0", "--out",
            str(episodes))
    edgevln("eval", "--agent", "driver", *model, "--episodes", str(episodes), "--steps",
            "--out", str(x86 / "eval"))

    # The same files on both sides: everything equal, exit 0.
    same = args.work / "same"
    shutil.copytree(x86, same)
    status, report = compare(args, same)
    check(status == 0, "identical runs failed the comparison:\n" + report)
    check("actions equal on 2 of 2" in report, report)
    check("largest difference 0 " in report, report)

    # The other machine: one episode parts at its second model call's first action, where that
    # call's margin differs; a margin of an earlier call moves by 0.05.
    other = args.work / "other"
    shutil.copytree(x86, other)
    results = lines(other / "eval" / "results.jsonl")
    parting = results[1]
    steps_path = other / "eval" / "steps" / f"{parting['episode_id']}.jsonl"
    steps = lines(steps_path)
    calls = [s for s in steps if s["generated"]]
    check(len(calls) >= 2, f"episode {parting['episode_id']} made fewer than 2 model calls")
    first, second = calls[0], calls[1]
    at = second["step"]
    new_action = (int(parting["actions"][at]) + 1) % 3 + 1  # another action, not STOP
    parting["actions"] = parting["actions"][:at] + str(new_action)
    write_lines(other / "eval" / "results.jsonl", results)
    first["decision_margin"] += 0.05
    second["decision_margin"] += 0.01
    second["action"] = new_action
    write_lines(steps_path, steps[:at] + [second])
    status, report = compare(args, other)
    check(status == 0, "a parting procedural episode must be reported, not gated:\n" + report)
    check("actions equal on 1 of 2" in report, report)
    check(f"episode {parting['episode_id']}: first differs at step {at}" in report, report)
    check(f"its call at step {at} had margins" in report, report)
    check("largest difference 0.05 (episode " + str(parting["episode_id"]) + ", step " +
          str(first["step"]) + ")" in report, report)

    # The bench episode gates: a margin moved past the bound fails, as does a different action.
    replay = lines(other / "bench-episode.jsonl")
    call = next(s for s in replay if "decision_margin" in s)
    call["decision_margin"] += 0.2
    write_lines(other / "bench-episode.jsonl", replay)
    status, report = compare(args, other)
    check(status == 1 and "moved by more than the bound 0.1" in report, report)
    status, report = compare(args, other, "--margin-bound", "0.3")
    check(status == 0, report)
    replay[-1]["action"] = (replay[-1]["action"] + 1) % 4
    write_lines(other / "bench-episode.jsonl", replay)
    status, report = compare(args, other, "--margin-bound", "0.3")
    check(status == 1 and f"actions equal on {len(replay) - 1} of {len(replay)}" in report,
          report)
    print("compare_runs: identical, parting and gated runs reported as expected")


if __name__ == "__main__":
    main()
