"""`edgevln synth --llm-local-heads`: under Hugging Face's Qwen2 semantics (the independent
reference), the first KV group of every layer attends to the latest positions and the other
group does not; without the flag no head does. Runs the reference on 512 random tokens of the
tiny LLM and measures, per head, the attention mass within the last 40 positions at every
position from 256 on (uniform attention would put 40/n there, at most 16 %). Also: the two
files differ only in the first KV group's query/key rows, and there only in one RoPE pair."""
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

    masses, files = {}, {}
    for local in (True, False):
        work = os.path.join(args.work, "local-heads" if local else "plain-heads")
        cmd = [args.edgevln, "synth", "--preset", "tiny", "--weight-type", "f32", "--ffn-type",
               "f32", "--tied-output", "--seed", "3", "--llm-init-std", "0.0625", "--parts", "llm",
               "--out", work]
        subprocess.run(cmd + (["--llm-local-heads"] if local else []), check=True,
                       stdout=subprocess.DEVNULL)
        g = reference.Gguf(os.path.join(work, "llm.gguf"), gguf)
        files[local] = g
        ids = torch.tensor(np.random.default_rng(7).integers(0, 150000, size=512))
        attentions = []
        with torch.no_grad():
            reference.qwen2_forward(g, g.t("token_embd.weight")[ids], attentions)
        masses[local] = near_mass(attentions, 512)

    failures = []
    g = files[True]
    heads = g.field("qwen2.attention.head_count")
    group = heads // g.field("qwen2.attention.head_count_kv")  # query heads on KV head 0
    d = g.field("qwen2.embedding_length") // heads
    pair = None
    for name in g.tensors:
        local, plain = g.t(name), files[False].t(name)
        changed = local != plain  # weights in PyTorch layout [output, input]
        rows = sorted(int(r) for r in (changed.any(dim=1) if local.dim() == 2 else changed)
                      .nonzero().flatten())
        if not name.endswith(("attn_q.weight", "attn_q.bias", "attn_k.weight", "attn_k.bias")):
            if rows:
                failures.append(f"{name}: differs from the plain init")
            continue
        if pair is None and rows:
            pair = rows[0] % d
        heads_written = group if "attn_q" in name else 1
        expected = sorted(h * d + pair + half for h in range(heads_written) for half in (0, d // 2))
        if pair is None or rows != expected:
            failures.append(f"{name}: rows {rows} differ, expected {expected}")
        elif name.endswith(".weight") and local[rows].abs().max() != 0:
            failures.append(f"{name}: the pair's rows are not zero")
        elif name.endswith(".bias") and not (local[pair] > 0 and local[pair + d // 2] == 0):
            failures.append(f"{name}: expected (b, 0) in the pair, got "
                            f"({local[pair]}, {local[pair + d // 2]})")
    print(f"local heads: RoPE pair {pair} of head width {d}, {group} query heads per KV head")
    for layer, heads in enumerate(masses[True]):
        for h, (least, most) in enumerate(heads):
            print(f"local heads: layer {layer} head {h}: mass on the last {NEAR} "
                  f"{least:.3f}..{most:.3f}")
            if h < group and least < 0.7:
                failures.append(f"layer {layer} head {h} (first KV group) keeps only {least:.3f}")
            if h >= group and most > 0.5:
                failures.append(f"layer {layer} head {h} (second KV group) keeps {most:.3f}")
    for layer, heads in enumerate(masses[False]):
        for h, (least, most) in enumerate(heads):
            print(f"plain init: layer {layer} head {h}: mass on the last {NEAR} "
                  f"{least:.3f}..{most:.3f}")
            if most > 0.5:
                failures.append(f"plain init: layer {layer} head {h} keeps {most:.3f}")
    for f in failures:
        print("FAIL:", f)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
