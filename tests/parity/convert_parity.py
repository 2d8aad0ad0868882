"""Conversion parity: a small random StreamVLN checkpoint in the real Hugging Face layout is
converted by `edgevln convert`; an independent PyTorch forward that reads the safetensors by
their Hugging Face names (SigLIP + mlp2x_gelu + get_2dPool, Qwen2ForCausalLM semantics,
float64) must agree with EdgeVLN on the pooled vision embeddings, the logits of a
StreamVLN-format prompt with image blocks, and the tapped layer's hidden states. The converter's
name mapping is cross-checked against gguf-py's tensor_mapping.py wherever that covers a name."""
import argparse
import json
import math
import os
import subprocess
import sys

import numpy as np
import torch
import torch.nn.functional as F
from PIL import Image

import hf_checkpoint


def relative_error(actual, expected):
    actual = torch.as_tensor(np.asarray(actual), dtype=torch.float64)
    return float((actual - expected).norm() / expected.norm())


def siglip_streamvln(ck, image_path):
    """LLaVA's SigLipVisionTower as StreamVLN builds it (last layer deleted, hidden_states[-1],
    no post_layernorm), the mlp2x_gelu projector, then get_2dPool(stride 2, bilinear)."""
    vc = ck.config["vision_config"]
    size, patch, heads = vc["image_size"], vc["patch_size"], vc["num_attention_heads"]
    eps = vc["layer_norm_eps"]
    t = hf_checkpoint.TOWER
    image = Image.open(image_path).convert("RGB").resize((size, size), Image.BICUBIC)
    x = torch.tensor(np.asarray(image), dtype=torch.float64) / 255.0
    x = ((x - 0.5) / 0.5).permute(2, 0, 1).unsqueeze(0)
    h = F.conv2d(x, ck[t + "embeddings.patch_embedding.weight"],
                 ck[t + "embeddings.patch_embedding.bias"], stride=patch)
    h = h.flatten(2).transpose(1, 2)[0] + ck[t + "embeddings.position_embedding.weight"]
    width = h.shape[1]
    hd = width // heads
    for l in range(vc["num_hidden_layers"] - 1):  # del encoder.layers[-1:]
        p = t + f"encoder.layers.{l}."
        lin = lambda z, n: F.linear(z, ck[p + n + ".weight"], ck[p + n + ".bias"])
        n = F.layer_norm(h, (width,), ck[p + "layer_norm1.weight"], ck[p + "layer_norm1.bias"], eps)
        q, k, v = (lin(n, f"self_attn.{s}_proj").view(-1, heads, hd).transpose(0, 1) for s in "qkv")
        a = torch.softmax(q @ k.transpose(1, 2) * hd ** -0.5, dim=-1) @ v
        h = h + lin(a.transpose(0, 1).reshape(-1, width), "self_attn.out_proj")
        n = F.layer_norm(h, (width,), ck[p + "layer_norm2.weight"], ck[p + "layer_norm2.bias"], eps)
        h = h + lin(F.gelu(lin(n, "mlp.fc1"), approximate="tanh"), "mlp.fc2")
    y = F.linear(h, ck["model.mm_projector.0.weight"], ck["model.mm_projector.0.bias"])
    y = F.linear(torch.nn.GELU()(y), ck["model.mm_projector.2.weight"], ck["model.mm_projector.2.bias"])
    grid = size // patch
    y = y.view(1, grid, grid, -1).permute(0, 3, 1, 2)
    out = [math.ceil(grid / 2), math.ceil(grid / 2)]
    y = F.interpolate(y, size=out, mode="bilinear")
    return y.permute(0, 2, 3, 1).reshape(out[0] * out[1], -1)


def qwen2_causal_lm(ck, rows):
    """Qwen2ForCausalLM on input embeddings: (hidden_states as output_hidden_states, logits)."""
    c = ck.config
    heads, kv_heads, eps = c["num_attention_heads"], c["num_key_value_heads"], c["rms_norm_eps"]
    n, width = rows.shape
    hd = width // heads
    inv_freq = 1.0 / (c["rope_theta"] ** (torch.arange(0, hd, 2, dtype=torch.float64) / hd))
    freqs = torch.outer(torch.arange(n, dtype=torch.float64), inv_freq)
    cos, sin = torch.cat((freqs, freqs), -1).cos(), torch.cat((freqs, freqs), -1).sin()
    rot = lambda z: torch.cat((-z[..., hd // 2:], z[..., :hd // 2]), -1)
    rms = lambda z, w: z * torch.rsqrt(z.pow(2).mean(-1, keepdim=True) + eps) * w
    mask = torch.full((n, n), float("-inf"), dtype=torch.float64).triu(1)
    h, hidden = rows, [rows]
    for l in range(c["num_hidden_layers"]):
        p = f"model.layers.{l}."
        x = rms(h, ck[p + "input_layernorm.weight"])
        proj = lambda s, nh: F.linear(x, ck[p + f"self_attn.{s}_proj.weight"],
                                      ck[p + f"self_attn.{s}_proj.bias"]).view(n, nh, hd).transpose(0, 1)
        q, k, v = proj("q", heads), proj("k", kv_heads), proj("v", kv_heads)
        q, k = q * cos + rot(q) * sin, k * cos + rot(k) * sin
        k = k.repeat_interleave(heads // kv_heads, 0)
        v = v.repeat_interleave(heads // kv_heads, 0)
        a = torch.softmax(q @ k.transpose(1, 2) / math.sqrt(hd) + mask, -1) @ v
        h = h + F.linear(a.transpose(0, 1).reshape(n, width), ck[p + "self_attn.o_proj.weight"])
        x = rms(h, ck[p + "post_attention_layernorm.weight"])
        g = F.linear(x, ck[p + "mlp.gate_proj.weight"])
        u = F.linear(x, ck[p + "mlp.up_proj.weight"])
        h = h + F.linear(F.silu(g) * u, ck[p + "mlp.down_proj.weight"])
        hidden.append(h)
    final = rms(h, ck["model.norm.weight"])
    hidden[-1] = final
    return hidden, F.linear(final, ck["lm_head.weight"])


def cross_check_mapping(mapping, gguf, n_layers, n_vision_layers):
    llm_map = gguf.get_tensor_name_map(gguf.MODEL_ARCH.QWEN2, n_layers)
    mmproj_map = gguf.get_tensor_name_map(gguf.MODEL_ARCH.MMPROJ, n_vision_layers)
    covered, bad = 0, []
    for hf, ours in mapping:
        if hf.startswith("model.vision_tower."):
            # tensor_mapping.py knows vision_tower.vision_model.*, not LLaVA's doubled prefix.
            theirs = mmproj_map.get_name(hf[len("model."):].replace("vision_tower.vision_tower.", "vision_tower.", 1),
                                         try_suffixes=(".weight", ".bias"))
        else:
            theirs = llm_map.get_name(hf, try_suffixes=(".weight", ".bias"))
        if theirs is None:
            continue
        covered += 1
        if ours == "(dropped)":
            if not theirs.startswith("v.post_ln") and ".blk." not in "." + theirs:
                bad.append((hf, ours, theirs))
        elif theirs != ours:
            bad.append((hf, ours, theirs))
    return covered, bad


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--edgevln", required=True)
    ap.add_argument("--gguf-py", required=True)
    ap.add_argument("--vocab", required=True)
    ap.add_argument("--work", required=True)
    ap.add_argument("--tolerance", type=float, default=1e-3)
    args = ap.parse_args()
    sys.path.insert(0, args.gguf_py)
    import gguf

    work = os.path.join(args.work, "convert")
    hf_dir, out = os.path.join(work, "hf"), os.path.join(work, "gguf")
    hf_checkpoint.write_checkpoint(hf_dir, args.vocab, gguf, seed=3)
    run = subprocess.run([args.edgevln, "convert", hf_dir, "--out", out, "--type", "f32",
                          "--vocab", args.vocab, "--print-map"], check=True, capture_output=True,
                         text=True)
    mapping = [tuple(x.strip() for x in line.split(" -> ")) for line in run.stdout.splitlines()
               if " -> " in line]
    mapping = [(hf, rest.split()[0]) for hf, rest in mapping]
    ck = hf_checkpoint.HfCheckpoint(hf_dir)
    c = ck.config
    covered, bad = cross_check_mapping(mapping, gguf, c["num_hidden_layers"],
                                       c["vision_config"]["num_hidden_layers"])
    print(f"name mapping: {len(mapping)} tensors, {covered} covered by gguf-py's tensor_mapping.py, "
          f"{len(bad)} disagree")
    for b in bad:
        print("  disagree:", b)
    failed = bool(bad) or covered < len(mapping) - 8  # only mm_projector.* is outside its tables

    rng = np.random.default_rng(9)
    paths = []
    for i, (w, h) in enumerate([(160, 120), (97, 61), (98, 98)]):
        pixels = rng.integers(0, 256, size=(h, w, 3), dtype=np.uint8)
        pixels[h // 4: h // 2, w // 3: w // 2] = [30, 200, 30]
        path = os.path.join(work, f"frame{i}.png")
        Image.fromarray(pixels).save(path)
        paths.append(path)
    vision_ref = [siglip_streamvln(ck, p) for p in paths]

    emb = os.path.join(work, "embeddings.npy")
    subprocess.run([args.edgevln, "encode", "--vision", os.path.join(out, "vision.gguf"),
                    "--out", emb, "--image", *paths], check=True, stdout=subprocess.DEVNULL)
    ours = np.load(emb)
    errors = {}
    for i, ref in enumerate(vision_ref):
        errors[f"vision embeddings {os.path.basename(paths[i])} ({ref.shape[0]}x{ref.shape[1]})"] = \
            relative_error(ours[i], ref)

    tap = 2
    dump = os.path.join(work, "dump")
    subprocess.run([args.edgevln, "turn", "--model", os.path.join(out, "llm.gguf"),
                    "--vision", os.path.join(out, "vision.gguf"),
                    "--instruction", "Go down the hallway and stop next to the plant.",
                    "--memory", paths[0], paths[1], "--image", paths[2], "--tap-layer", str(tap),
                    "--max-tokens", "2", "--exact-attention", "--dump", dump],
                   check=True, stdout=subprocess.DEVNULL)
    segments = json.load(open(os.path.join(dump, "prompt.json")))["segments"]
    table = ck["model.embed_tokens.weight"]
    ref_image_rows = torch.cat(vision_ref)  # memory frames, then the current frame
    rows, tapped, n_images = [], [], 0
    for s in segments:
        start = sum(r.shape[0] for r in rows)
        if "tokens" in s:
            rows.append(table[torch.tensor(s["tokens"], dtype=torch.long)])
        else:
            first, last = s["rows"]
            rows.append(ref_image_rows[first:last])
            n_images += 1
            if s["tap"]:
                tapped.extend(range(start, start + last - first))
    hidden, logits = qwen2_causal_lm(ck, torch.cat(rows))
    ours_logits = np.load(os.path.join(dump, "logits.npy"))
    errors["LLM logits after the prompt"] = relative_error(ours_logits, logits[-1])
    errors[f"hidden_states[{tap}] of the current frame"] = \
        relative_error(np.load(os.path.join(dump, "tap.npy")), hidden[tap][tapped])
    print(f"prompt: {sum(r.shape[0] for r in rows)} positions, {n_images} image blocks, "
          f"{len(tapped)} tapped rows; vocabulary {logits.shape[-1]}")
    for name, err in errors.items():
        print(f"{name}: relative error {err:.2e}")
    if int(np.argmax(ours_logits)) != int(torch.argmax(logits[-1])):
        print("greedy token differs")
        failed = True
    meta = gguf.GGUFReader(os.path.join(out, "llm.gguf")).fields
    penalty = float(meta["edgevln.generation.repetition_penalty"].parts[-1][0])
    if abs(penalty - 1.05) > 1e-6:
        print(f"repetition_penalty {penalty}, expected 1.05")
        failed = True
    worst = max(errors.values())
    if failed or worst > args.tolerance:
        print("FAIL")
        return 1
    print(f"PASS: worst relative error {worst:.2e} <= {args.tolerance}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
