"""Independent PyTorch reference of StreamVLN's vision path and Qwen2 forward.

Written from Hugging Face's published semantics (SiglipVisionModel, LLaVA-Video's
mlp2x_gelu projector and get_2dPool, Qwen2ForCausalLM) and read from a GGUF with llama.cpp's
gguf-py; it shares no code with EdgeVLN. Computes in float64.
"""
import math

import numpy as np
import torch
import torch.nn.functional as F
from PIL import Image


class Gguf:
    def __init__(self, path, gguf_module):
        self.reader = gguf_module.GGUFReader(path)
        self.tensors = {t.name: t for t in self.reader.tensors}

    def field(self, key):
        f = self.reader.fields[key]
        if len(f.types) > 1 or f.types[0].name == "ARRAY":
            return [f.parts[i].tolist()[0] for i in f.data]
        value = f.parts[f.data[0]]
        if f.types[0].name == "STRING":
            return bytes(value).decode()
        return value.tolist()[0]

    def has(self, key):
        return key in self.reader.fields

    def t(self, name):
        """The tensor in PyTorch layout (ggml's ne reversed), float64."""
        tensor = self.tensors[name]
        data = np.array(tensor.data)
        if data.dtype == np.float16 or data.dtype == np.float32:
            shape = [int(n) for n in reversed(tensor.shape.tolist())]
            return torch.tensor(data.astype(np.float64).reshape(shape))
        raise ValueError(f"{name}: reference reads F32/F16 tensors only, got {tensor.tensor_type}")


def preprocess(image_path, size, mean, std):
    """SiglipImageProcessor: PIL bicubic squash-resize, rescale 1/255, normalize."""
    image = Image.open(image_path).convert("RGB").resize((size, size), Image.BICUBIC)
    x = torch.tensor(np.asarray(image), dtype=torch.float64) / 255.0
    x = (x - torch.tensor(mean, dtype=torch.float64)) / torch.tensor(std, dtype=torch.float64)
    return x.permute(2, 0, 1).unsqueeze(0)


def vision_forward(g, image_path):
    size = g.field("clip.vision.image_size")
    patch = g.field("clip.vision.patch_size")
    heads = g.field("clip.vision.attention.head_count")
    eps = g.field("clip.vision.attention.layer_norm_epsilon")
    layers = g.field("edgevln.vision.feature_layer")
    mean = g.field("clip.vision.image_mean")
    std = g.field("clip.vision.image_std")
    x = preprocess(image_path, size, mean, std)
    h = F.conv2d(x, g.t("v.patch_embd.weight"), g.t("v.patch_embd.bias"), stride=patch)
    h = h.flatten(2).transpose(1, 2)[0]  # [tokens, width], row-major over the patch grid
    h = h + g.t("v.position_embd.weight")
    width = h.shape[1]
    hd = width // heads
    for l in range(layers):
        p = f"v.blk.{l}."
        n = F.layer_norm(h, (width,), g.t(p + "ln1.weight"), g.t(p + "ln1.bias"), eps)
        q = F.linear(n, g.t(p + "attn_q.weight"), g.t(p + "attn_q.bias"))
        k = F.linear(n, g.t(p + "attn_k.weight"), g.t(p + "attn_k.bias"))
        v = F.linear(n, g.t(p + "attn_v.weight"), g.t(p + "attn_v.bias"))
        q, k, v = (t.view(-1, heads, hd).transpose(0, 1) for t in (q, k, v))
        a = torch.softmax(q @ k.transpose(1, 2) / math.sqrt(hd), dim=-1) @ v
        a = a.transpose(0, 1).reshape(-1, width)
        h = h + F.linear(a, g.t(p + "attn_out.weight"), g.t(p + "attn_out.bias"))
        n = F.layer_norm(h, (width,), g.t(p + "ln2.weight"), g.t(p + "ln2.bias"), eps)
        m = F.gelu(F.linear(n, g.t(p + "ffn_up.weight"), g.t(p + "ffn_up.bias")), approximate="tanh")
        h = h + F.linear(m, g.t(p + "ffn_down.weight"), g.t(p + "ffn_down.bias"))
    # No post_layernorm: StreamVLN takes the encoder's last hidden state.
    y = F.linear(h, g.t("mm.0.weight"), g.t("mm.0.bias"))
    y = torch.nn.GELU()(y)
    y = F.linear(y, g.t("mm.2.weight"), g.t("mm.2.bias"))
    grid = size // patch
    out = math.ceil(grid / 2)
    y = y.view(1, grid, grid, -1).permute(0, 3, 1, 2)
    y = F.interpolate(y, size=(out, out), mode="bilinear", align_corners=False)
    return y.permute(0, 2, 3, 1).reshape(out * out, -1)


def rms_norm(x, weight, eps):
    return x * torch.rsqrt(x.pow(2).mean(-1, keepdim=True) + eps) * weight


def rotate_half(x):
    half = x.shape[-1] // 2
    return torch.cat((-x[..., half:], x[..., :half]), dim=-1)


def qwen2_forward(g, rows, attentions=None):
    """rows: [n, hidden] input embeddings at positions 0..n-1. Returns (hidden_states, logits)
    with hidden_states[k] as Hugging Face's output_hidden_states (0 = embeddings). A list given
    as `attentions` receives each layer's attention probabilities, [heads, n, n], as Hugging
    Face's output_attentions."""
    a = "qwen2."
    n_layer = g.field(a + "block_count")
    heads = g.field(a + "attention.head_count")
    kv_heads = g.field(a + "attention.head_count_kv")
    eps = g.field(a + "attention.layer_norm_rms_epsilon")
    theta = g.field(a + "rope.freq_base")
    h = rows
    n, width = h.shape
    hd = width // heads
    pos = torch.arange(n, dtype=torch.float64)
    inv_freq = 1.0 / (theta ** (torch.arange(0, hd, 2, dtype=torch.float64) / hd))
    freqs = torch.outer(pos, inv_freq)
    emb = torch.cat((freqs, freqs), dim=-1)
    cos, sin = emb.cos(), emb.sin()
    mask = torch.full((n, n), float("-inf"), dtype=torch.float64).triu(1)
    hidden = [h]
    for l in range(n_layer):
        p = f"blk.{l}."
        x = rms_norm(h, g.t(p + "attn_norm.weight"), eps)
        q = F.linear(x, g.t(p + "attn_q.weight"), g.t(p + "attn_q.bias")).view(n, heads, hd).transpose(0, 1)
        k = F.linear(x, g.t(p + "attn_k.weight"), g.t(p + "attn_k.bias")).view(n, kv_heads, hd).transpose(0, 1)
        v = F.linear(x, g.t(p + "attn_v.weight"), g.t(p + "attn_v.bias")).view(n, kv_heads, hd).transpose(0, 1)
        q = q * cos + rotate_half(q) * sin
        k = k * cos + rotate_half(k) * sin
        k = k.repeat_interleave(heads // kv_heads, dim=0)
        v = v.repeat_interleave(heads // kv_heads, dim=0)
        probs = torch.softmax(q @ k.transpose(1, 2) / math.sqrt(hd) + mask, dim=-1)
        if attentions is not None:
            attentions.append(probs)
        att = probs @ v
        h = h + F.linear(att.transpose(0, 1).reshape(n, width), g.t(p + "attn_output.weight"))
        x = rms_norm(h, g.t(p + "ffn_norm.weight"), eps)
        gate = F.linear(x, g.t(p + "ffn_gate.weight"))
        up = F.linear(x, g.t(p + "ffn_up.weight"))
        h = h + F.linear(F.silu(gate) * up, g.t(p + "ffn_down.weight"))
        hidden.append(h)
    final = rms_norm(h, g.t("output_norm.weight"), eps)
    hidden[-1] = final  # Hugging Face's last hidden state carries the final norm
    head = "output.weight" if "output.weight" in g.tensors else "token_embd.weight"  # tied
    return hidden, F.linear(final, g.t(head))


def relative_error(actual, expected):
    actual = torch.as_tensor(np.asarray(actual), dtype=torch.float64)
    expected = torch.as_tensor(expected, dtype=torch.float64)
    return float((actual - expected).norm() / expected.norm())
