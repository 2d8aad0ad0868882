"""`edgevln synth --llm-local-heads`: under Hugging Face's Qwen2 semantics (the independent
reference), the first KV group of every layer attends to the latest positions and the other
group does not; without the flag no head does. Runs the reference on 512 random tokens of the
tiny LLM and measures, per head, the attention mass within the last 40 positions at every
position from 256 on (uniform attention would put 40/n there, at most 16 %)."""
import argparse
import os
import subprocess
import sys

import numpy as np
import torch

import reference

NEAR = 40


def near_mass(attentions, n):
    """Per layer and head: the least, over positions 256..n-1, of the mass on the last NEAR."""
    out = []
    for probs in attentions:
        per_head = []
        for h in range(probs.shape[0]):
            masses = [probs[h, i, i - NEAR + 1:i + 1].sum().item() for i in range(256, n)]
            per_head.append((min(masses), max(masses)))
        out.append(per_head)
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--edgevln", required=True)
    ap.add_argument("--gguf-py", required=True)
    ap.add_argument("--work", required=True)
    args = ap.parse_args()
    sys.path.insert(0, args.gguf_py)
    import gguf

    masses = {}
    for local in (True, False):
        work = os.path.join(args.work, "local-heads" if local else "plain-heads")
        cmd = [args.edgevln, "synth", "--preset", "tiny", "--weight-type", "f32", "--ffn-type",
               "f32", "--tied-output", "--seed", "3", "--llm-init-std", "0.0625", "--parts", "llm",
               "--out", work]
        subprocess.run(cmd + (["--llm-local-heads"] if local else []), check=True,
                       stdout=subprocess.DEVNULL)
        g = reference.Gguf(os.path.join(work, "llm.gguf"), gguf)
        ids = torch.tensor(np.random.default_rng(7).integers(0, 150000, size=512))
        attentions = []
        with torch.no_grad():
            reference.qwen2_forward(g, g.t("token_embd.weight")[ids], attentions)
        masses[local] = near_mass(attentions, 512)

    failures = []
    for layer, heads in enumerate(masses[True]):
        group = len(heads) // 2  # tiny: 4 query heads on 2 KV heads
        for h, (least, most) in enumerate(heads):
            print(f"local heads: layer {layer} head {h}: mass on the last {NEAR} "
                  f"{least:.3f}..{most:.3f}")
            if h < group and least < 0.7:
                failures.append(f"layer {layer} head {h} (first KV group) keeps only {least:.3f}")
            if h >= group and most > 0.5:
                failures.append(f"layer {layer} head {h} (second KV group) keeps {most:.3f}")
    for layer, heads in enumerate(masses[False]):
        for h, (least, most) in enumerate(heads):
            if most > 0.5:
                failures.append(f"plain init: layer {layer} head {h} keeps {most:.3f}")
    for f in failures:
        print("FAIL:", f)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
