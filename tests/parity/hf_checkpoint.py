"""A small random StreamVLN checkpoint in the real Hugging Face (LLaVA-Video) layout: real tensor
names, real safetensors files (sharded, with model.safetensors.index.json), config.json,
generation_config.json and tokenizer files; and a reader of it by those names.

The safetensors format is written and read here by hand (no `safetensors` package): an 8-byte
little-endian header length N, N bytes of JSON {name: {dtype, shape, data_offsets: [b, e]},
"__metadata__": {...}}, then the raw bytes.
"""
import json
import os
import struct

import numpy as np
import torch

TOWER = "model.vision_tower.vision_tower.vision_model."

# Small but shaped like StreamVLN: GQA, biases, untied head, a padded vocabulary, an odd patch
# grid (7x7 -> 4x4), and a tower that still holds the layer StreamVLN deletes.
CONFIG = {
    "architectures": ["StreamVLNForCausalLM"], "model_type": "llava_qwen",
    "hidden_size": 64, "intermediate_size": 128, "num_hidden_layers": 3,
    "num_attention_heads": 4, "num_key_value_heads": 2, "vocab_size": 152064,
    "rms_norm_eps": 1e-6, "rope_theta": 1000000.0, "max_position_embeddings": 32768,
    "hidden_act": "silu", "tie_word_embeddings": False, "torch_dtype": "bfloat16",
    "rope_scaling": None, "mm_projector_type": "mlp2x_gelu", "mm_hidden_size": 32,
    "mm_vision_tower": "google/siglip-so400m-patch14-384", "mm_vision_select_layer": -2,
    "mm_spatial_pool_mode": "bilinear",
    "vision_config": {"hidden_size": 32, "intermediate_size": 64, "num_attention_heads": 2,
                      "num_hidden_layers": 3, "image_size": 98, "patch_size": 14,
                      "layer_norm_eps": 1e-6, "hidden_act": "gelu_pytorch_tanh"},
}
# StreamVLN-8B as its config.json reads (Qwen2-7B + LLaVA-Video keys); the SigLIP tower's
# geometry comes from mm_vision_tower (no vision_config), and the tower keeps all 27 layers.
CONFIG_8B = {k: v for k, v in CONFIG.items() if k != "vision_config"}
CONFIG_8B.update({"hidden_size": 3584, "intermediate_size": 18944, "num_hidden_layers": 28,
                  "num_attention_heads": 28, "num_key_value_heads": 4, "mm_hidden_size": 1152})
SIGLIP_SO400M = {"hidden_size": 1152, "intermediate_size": 4304, "num_attention_heads": 16,
                 "num_hidden_layers": 27, "image_size": 384, "patch_size": 14}
GENERATION = {"do_sample": True, "eos_token_id": [151645, 151643], "pad_token_id": 151643,
              "repetition_penalty": 1.05, "temperature": 0.7, "top_k": 20, "top_p": 0.8}
ADDED = {151643: "<|endoftext|>", 151644: "<|im_start|>", 151645: "<|im_end|>",
         151646: "<image>", 151647: "<memory>"}


def tensor_shapes(c):
    e, f, v = c["hidden_size"], c["intermediate_size"], c["vocab_size"]
    kv = e // c["num_attention_heads"] * c["num_key_value_heads"]
    vc = c.get("vision_config", SIGLIP_SO400M)
    w, vf, p = vc["hidden_size"], vc["intermediate_size"], vc["patch_size"]
    g = vc["image_size"] // p
    s = {"model.embed_tokens.weight": (v, e)}
    for l in range(c["num_hidden_layers"]):
        q = f"model.layers.{l}."
        s.update({q + "input_layernorm.weight": (e,), q + "self_attn.q_proj.weight": (e, e),
                  q + "self_attn.q_proj.bias": (e,), q + "self_attn.k_proj.weight": (kv, e),
                  q + "self_attn.k_proj.bias": (kv,), q + "self_attn.v_proj.weight": (kv, e),
                  q + "self_attn.v_proj.bias": (kv,), q + "self_attn.o_proj.weight": (e, e),
                  q + "post_attention_layernorm.weight": (e,),
                  q + "mlp.gate_proj.weight": (f, e), q + "mlp.up_proj.weight": (f, e),
                  q + "mlp.down_proj.weight": (e, f)})
    s["model.norm.weight"] = (e,)
    s["lm_head.weight"] = (v, e)
    s[TOWER + "embeddings.patch_embedding.weight"] = (w, 3, p, p)
    s[TOWER + "embeddings.patch_embedding.bias"] = (w,)
    s[TOWER + "embeddings.position_embedding.weight"] = (g * g, w)
    for l in range(vc["num_hidden_layers"]):  # all of them: the converter drops the last
        q = TOWER + f"encoder.layers.{l}."
        for proj in ("q_proj", "k_proj", "v_proj", "out_proj"):
            s[q + f"self_attn.{proj}.weight"] = (w, w)
            s[q + f"self_attn.{proj}.bias"] = (w,)
        for norm in ("layer_norm1", "layer_norm2"):
            s[q + norm + ".weight"] = (w,)
            s[q + norm + ".bias"] = (w,)
        s[q + "mlp.fc1.weight"] = (vf, w)
        s[q + "mlp.fc1.bias"] = (vf,)
        s[q + "mlp.fc2.weight"] = (w, vf)
        s[q + "mlp.fc2.bias"] = (w,)
    s[TOWER + "post_layernorm.weight"] = (w,)
    s[TOWER + "post_layernorm.bias"] = (w,)
    s["model.mm_projector.0.weight"] = (e, w)
    s["model.mm_projector.0.bias"] = (e,)
    s["model.mm_projector.2.weight"] = (e, e)
    s["model.mm_projector.2.bias"] = (e,)
    return s


def random_tensor(name, shape, gen):
    if name.endswith("norm.weight") or "layer_norm" in name and name.endswith(".weight") \
            or name.endswith("layernorm.weight"):
        t = 1.0 + 0.1 * torch.randn(shape, generator=gen)
    elif name.endswith(".bias"):
        t = 0.02 * torch.randn(shape, generator=gen)
    elif "position_embedding" in name:
        t = 0.5 * torch.randn(shape, generator=gen)
    elif name.startswith("model.vision_tower") or name.startswith("model.mm_projector"):
        fan_in = int(np.prod(shape[1:]))
        t = torch.randn(shape, generator=gen) / np.sqrt(fan_in)
    else:
        t = 0.05 * torch.randn(shape, generator=gen)
    return t.to(torch.bfloat16)


def write_safetensors(path, shapes, make):
    """Streams one file: the header from the shapes, then each tensor as make(name) yields it
    (bf16), so a full-size checkpoint needs about one tensor of memory."""
    header, offset = {}, 0
    for name, shape in shapes.items():
        size = int(np.prod(shape)) * 2
        header[name] = {"dtype": "BF16", "shape": list(shape), "data_offsets": [offset, offset + size]}
        offset += size
    header["__metadata__"] = {"format": "pt"}
    text = json.dumps(header).encode()
    text += b" " * (-len(text) % 8)
    with open(path, "wb") as f:
        f.write(struct.pack("<Q", len(text)))
        f.write(text)
        for name, shape in shapes.items():
            t = make(name)
            if isinstance(t, np.ndarray):  # raw bf16 bits
                assert t.dtype == np.uint16 and t.size == int(np.prod(shape)), name
                f.write(t.tobytes())
                continue
            assert t.dtype == torch.bfloat16 and tuple(t.shape) == tuple(shape), name
            f.write(t.contiguous().view(torch.int16).numpy().tobytes())


def fast_bf16_bits(name, shape, rng):
    """Random bf16 bit patterns (sign, mantissa uniform; magnitude 2^-7..2^-5, norms 1..2):
    a full-size checkpoint in a minute, for size and speed figures, not for numerics."""
    n = int(np.prod(shape))
    bits = rng.integers(0, 1 << 16, n, dtype=np.uint16) & np.uint16(0x807F)
    if name.endswith("norm.weight") or name.endswith("layernorm.weight") or \
            ("layer_norm" in name and name.endswith(".weight")):
        return (bits & np.uint16(0x007F)) | np.uint16(127 << 7)
    exponent = rng.integers(120, 123, n, dtype=np.uint16) << np.uint16(7)
    return bits | exponent


def write_checkpoint(out, vocab_gguf, gguf_module, seed=0, config=None, fast=False):
    config = config or CONFIG
    os.makedirs(out, exist_ok=True)
    shapes = tensor_shapes(config)
    shard_of = lambda name: ("model-00002-of-00002.safetensors" if name.startswith(
        ("model.vision_tower", "model.mm_projector", "lm_head")) else "model-00001-of-00002.safetensors")
    weight_map = {name: shard_of(name) for name in shapes}
    for shard in sorted(set(weight_map.values())):
        names = {n: s for n, s in shapes.items() if weight_map[n] == shard}
        # Seeded per tensor name: the same bytes whatever the shard layout.
        name_seed = lambda n: seed * 1000003 + sum(ord(ch) * (i + 1) for i, ch in enumerate(n))
        if fast:
            make = lambda n: fast_bf16_bits(n, shapes[n], np.random.default_rng(name_seed(n)))
        else:
            make = lambda n: random_tensor(n, shapes[n], torch.Generator().manual_seed(name_seed(n)))
        write_safetensors(os.path.join(out, shard), names, make)
    with open(os.path.join(out, "model.safetensors.index.json"), "w") as f:
        json.dump({"metadata": {"total_size": sum(int(np.prod(s)) * 2 for s in shapes.values())},
                   "weight_map": weight_map}, f)
    with open(os.path.join(out, "config.json"), "w") as f:
        json.dump(config, f, indent=2)
    with open(os.path.join(out, "generation_config.json"), "w") as f:
        json.dump(GENERATION, f, indent=2)
    # Tokenizer files: the base vocabulary of the Qwen2 tokenizer and the added tokens.
    reader = gguf_module.GGUFReader(vocab_gguf)
    tokens = reader.fields["tokenizer.ggml.tokens"]
    types = reader.fields["tokenizer.ggml.token_type"]
    vocab = {}
    for i, (ti, yi) in enumerate(zip(tokens.data, types.data)):
        if int(types.parts[yi][0]) == 1:
            vocab[bytes(tokens.parts[ti]).decode()] = i
    with open(os.path.join(out, "vocab.json"), "w") as f:
        json.dump(vocab, f, ensure_ascii=False)
    with open(os.path.join(out, "tokenizer_config.json"), "w") as f:
        json.dump({"added_tokens_decoder": {str(i): {"content": c, "special": True}
                                            for i, c in ADDED.items()},
                   "model_max_length": 32768, "tokenizer_class": "Qwen2Tokenizer"}, f, indent=2)


class HfCheckpoint:
    """Reads a checkpoint folder by Hugging Face names (own safetensors reader), float64."""

    def __init__(self, folder):
        self.config = json.load(open(os.path.join(folder, "config.json")))
        index = json.load(open(os.path.join(folder, "model.safetensors.index.json")))
        self.where = {}
        for shard in sorted(set(index["weight_map"].values())):
            path = os.path.join(folder, shard)
            with open(path, "rb") as f:
                n = struct.unpack("<Q", f.read(8))[0]
                header = json.loads(f.read(n))
            for name, entry in header.items():
                if name != "__metadata__":
                    self.where[name] = (path, 8 + n, entry)

    def __getitem__(self, name):
        path, start, entry = self.where[name]
        b, e = entry["data_offsets"]
        with open(path, "rb") as f:
            f.seek(start + b)
            raw = f.read(e - b)
        if entry["dtype"] == "BF16":
            bits = np.frombuffer(raw, dtype=np.uint16).astype(np.uint32) << 16
            values = bits.view(np.float32)
        elif entry["dtype"] == "F32":
            values = np.frombuffer(raw, dtype=np.float32)
        else:
            raise ValueError(f"{name}: dtype {entry['dtype']}")
        return torch.tensor(values.astype(np.float64).reshape(entry["shape"]))


if __name__ == "__main__":
    import argparse
    import sys
    ap = argparse.ArgumentParser(description="write a random StreamVLN checkpoint in HF layout")
    ap.add_argument("out")
    ap.add_argument("--vocab", required=True, help="the Qwen2 tokenizer GGUF")
    ap.add_argument("--gguf-py", required=True)
    ap.add_argument("--size", choices=["small", "streamvln-8b"], default="small")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--fast", action="store_true", help="random bf16 bit patterns (quick, no torch RNG)")
    a = ap.parse_args()
    sys.path.insert(0, a.gguf_py)
    import gguf
    write_checkpoint(a.out, a.vocab, gguf, a.seed, CONFIG_8B if a.size == "streamvln-8b" else CONFIG,
                     fast=a.fast)
