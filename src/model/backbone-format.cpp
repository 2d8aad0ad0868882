#include "model/backbone-format.h"

#include <edgevln/edgevln.h>

#include <cmath>
#include <cstdio>

#include "gguf.h"
#include "model/gguf-writer.h"
#include "model/weight-scan.h"

namespace edgevln::model {

namespace {

const std::vector<ggml_type> kFloatTypes = {GGML_TYPE_F32, GGML_TYPE_F16, GGML_TYPE_BF16};

void require_string_value(const GgufFile& file, const char* key, const std::string& value,
                          const std::vector<std::string>& allowed) {
  for (const auto& option : allowed)
    if (value == option) return;
  std::string list;
  for (const auto& option : allowed) list += (list.empty() ? "" : "|") + option;
  throw Error(file.path() + ": key '" + key + "' is '" + value + "', expected " + list);
}

void require_positive(const GgufFile& file, const char* key, uint32_t value) {
  if (value == 0) throw Error(file.path() + ": key '" + key + "' is 0, expected > 0");
}

// A float the graph uses as it is: NaN, an infinity or a value out of `bound` would reach
// ggml's asserts or poison every output.
enum class Bound { any, non_negative, positive };
void require_finite(const GgufFile& file, const char* key, float value, Bound bound) {
  const bool inside = bound == Bound::any            ? true
                      : bound == Bound::non_negative ? value >= 0
                                                     : value > 0;
  if (std::isfinite(value) && inside) return;
  char shown[32];
  std::snprintf(shown, sizeof shown, "%g", static_cast<double>(value));
  throw Error(file.path() + ": key '" + key + "' is " + shown + ", expected a finite value" +
              (bound == Bound::any            ? ""
               : bound == Bound::non_negative ? " >= 0"
                                              : " > 0"));
}

}  // namespace

std::string llm_layer_tensor(uint32_t layer, const char* suffix) {
  return "blk." + std::to_string(layer) + "." + suffix;
}

std::string vision_layer_tensor(uint32_t layer, const char* suffix) {
  return "v.blk." + std::to_string(layer) + "." + suffix;
}

std::string tensor_part(const std::string& name) {
  auto has = [&](const char* text) { return name.find(text) != std::string::npos; };
  if (name.rfind("mm.", 0) == 0) return "vision.projector";
  if (name.rfind("v.", 0) == 0) return "vision.tower";
  if (name == "token_embd.weight") return "llm.embeddings";
  if (name == "output.weight") return "llm.output";
  if (has("ffn_gate") || has("ffn_up") || has("ffn_down")) return "llm.ffn";
  if (has("attn_q") || has("attn_k") || has("attn_v") || has("attn_output")) return "llm.attention";
  return "llm.norms";
}

LlmConfig read_llm_config(const GgufFile& file) {
  const std::string arch = file.get_string("general.architecture");
  if (arch != "qwen2")
    throw Error(file.path() + ": key 'general.architecture' is '" + arch +
                "', expected 'qwen2' (the LLM file of a backbone)");
  LlmConfig c;
  c.n_layer = file.get_u32("qwen2.block_count");
  c.n_embd = file.get_u32("qwen2.embedding_length");
  c.n_ff = file.get_u32("qwen2.feed_forward_length");
  c.n_head = file.get_u32("qwen2.attention.head_count");
  c.n_head_kv = file.get_u32("qwen2.attention.head_count_kv");
  c.n_ctx_train = file.get_u32("qwen2.context_length");
  c.rms_eps = file.get_f32("qwen2.attention.layer_norm_rms_epsilon");
  c.rope_theta = file.has_key("qwen2.rope.freq_base") ? file.get_f32("qwen2.rope.freq_base") : 1e4f;
  require_finite(file, "qwen2.attention.layer_norm_rms_epsilon", c.rms_eps, Bound::non_negative);
  require_finite(file, "qwen2.rope.freq_base", c.rope_theta, Bound::positive);
  c.n_vocab = static_cast<uint32_t>(file.get_array_size("tokenizer.ggml.tokens"));
  require_positive(file, "qwen2.block_count", c.n_layer);
  require_positive(file, "qwen2.embedding_length", c.n_embd);
  require_positive(file, "qwen2.attention.head_count", c.n_head);
  require_positive(file, "qwen2.attention.head_count_kv", c.n_head_kv);
  if (c.n_embd % c.n_head != 0 || c.n_head % c.n_head_kv != 0)
    throw Error(file.path() + ": heads do not divide: embedding_length " +
                std::to_string(c.n_embd) + ", head_count " + std::to_string(c.n_head) +
                ", head_count_kv " + std::to_string(c.n_head_kv));
  const int64_t e = c.n_embd, f = c.n_ff, v = c.n_vocab;
  const int64_t kv = e / c.n_head * c.n_head_kv;
  file.require_tensor("token_embd.weight", {e, v});
  file.require_tensor("output_norm.weight", {e}, kFloatTypes);
  // Absent output.weight = tied to token_embd, as llama.cpp's qwen2 loader reads it.
  if (file.find_tensor("output.weight")) file.require_tensor("output.weight", {e, v});
  for (uint32_t l = 0; l < c.n_layer; ++l) {
    file.require_tensor(llm_layer_tensor(l, "attn_norm.weight"), {e}, kFloatTypes);
    file.require_tensor(llm_layer_tensor(l, "attn_q.weight"), {e, e});
    file.require_tensor(llm_layer_tensor(l, "attn_q.bias"), {e}, kFloatTypes);
    file.require_tensor(llm_layer_tensor(l, "attn_k.weight"), {e, kv});
    file.require_tensor(llm_layer_tensor(l, "attn_k.bias"), {kv}, kFloatTypes);
    file.require_tensor(llm_layer_tensor(l, "attn_v.weight"), {e, kv});
    file.require_tensor(llm_layer_tensor(l, "attn_v.bias"), {kv}, kFloatTypes);
    file.require_tensor(llm_layer_tensor(l, "attn_output.weight"), {e, e});
    file.require_tensor(llm_layer_tensor(l, "ffn_norm.weight"), {e}, kFloatTypes);
    file.require_tensor(llm_layer_tensor(l, "ffn_gate.weight"), {e, f});
    file.require_tensor(llm_layer_tensor(l, "ffn_up.weight"), {e, f});
    file.require_tensor(llm_layer_tensor(l, "ffn_down.weight"), {f, e});
  }
  require_finite_weights(file, kScannedAtLoadElements);
  return c;
}

VisionConfig read_vision_config(const GgufFile& file) {
  const std::string arch = file.get_string("general.architecture");
  if (arch != "clip")
    throw Error(file.path() + ": key 'general.architecture' is '" + arch +
                "', expected 'clip' (the vision file of a backbone)");
  VisionConfig c;
  c.image_size = file.get_u32("clip.vision.image_size");
  c.patch_size = file.get_u32("clip.vision.patch_size");
  c.width = file.get_u32("clip.vision.embedding_length");
  c.n_ff = file.get_u32("clip.vision.feed_forward_length");
  c.n_head = file.get_u32("clip.vision.attention.head_count");
  c.n_layer_stored = file.get_u32("clip.vision.block_count");
  c.layer_norm_eps = file.get_f32("clip.vision.attention.layer_norm_epsilon");
  c.image_mean = file.get_f32_array("clip.vision.image_mean");
  c.image_std = file.get_f32_array("clip.vision.image_std");
  c.projection_dim = file.get_u32("clip.vision.projection_dim");
  c.feature_layer = file.get_u32_or(keys::kFeatureLayer, c.n_layer_stored);
  c.tower_gelu = file.get_string_or(keys::kTowerGelu, c.tower_gelu);
  c.projector_gelu = file.get_string_or(keys::kProjectorGelu, c.projector_gelu);
  c.pooling_mode = file.get_string_or(keys::kPoolingMode, c.pooling_mode);
  c.resize = file.get_string_or(keys::kImageResize, c.resize);
  const std::string projector = file.get_string_or(keys::kProjectorType, "mlp2x_gelu");

  require_positive(file, "clip.vision.block_count", c.n_layer_stored);
  require_positive(file, "clip.vision.patch_size", c.patch_size);
  require_positive(file, "clip.vision.attention.head_count", c.n_head);
  if (c.image_size < c.patch_size)
    throw Error(file.path() + ": key 'clip.vision.image_size' is " + std::to_string(c.image_size) +
                ", expected at least patch_size " + std::to_string(c.patch_size));
  if (c.width % c.n_head != 0)
    throw Error(file.path() + ": key 'clip.vision.embedding_length' " + std::to_string(c.width) +
                " is not divisible by attention.head_count " + std::to_string(c.n_head));
  if (c.feature_layer == 0 || c.feature_layer > c.n_layer_stored)
    throw Error(file.path() + ": key '" + keys::kFeatureLayer + "' is " +
                std::to_string(c.feature_layer) + ", expected 1.." +
                std::to_string(c.n_layer_stored) + " (clip.vision.block_count)");
  if (c.image_mean.size() != 3 || c.image_std.size() != 3)
    throw Error(file.path() + ": keys 'clip.vision.image_mean'/'image_std' need 3 values each");
  require_finite(file, "clip.vision.attention.layer_norm_epsilon", c.layer_norm_eps,
                 Bound::non_negative);
  for (float m : c.image_mean) require_finite(file, "clip.vision.image_mean", m, Bound::any);
  for (float s : c.image_std) require_finite(file, "clip.vision.image_std", s, Bound::positive);
  require_string_value(file, keys::kTowerGelu, c.tower_gelu, {"tanh", "erf"});
  require_string_value(file, keys::kProjectorGelu, c.projector_gelu, {"erf", "tanh"});
  require_string_value(file, keys::kPoolingMode, c.pooling_mode, {"bilinear"});
  require_string_value(file, keys::kImageResize, c.resize, {"bicubic"});
  require_string_value(file, keys::kProjectorType, projector, {"mlp2x_gelu"});
  const uint32_t grid = c.patch_grid();
  c.pooled_grid = file.get_u32_or(keys::kPoolingGrid, c.default_pooled_grid());
  if (c.pooled_grid == 0 || c.pooled_grid > grid)
    throw Error(file.path() + ": key '" + keys::kPoolingGrid + "' is " +
                std::to_string(c.pooled_grid) + ", expected 1.." + std::to_string(grid));

  const int64_t w = c.width, f = c.n_ff, p = c.patch_size;
  file.require_tensor("v.patch_embd.weight", {p, p, 3, w}, kFloatTypes);
  file.require_tensor("v.patch_embd.bias", {w}, kFloatTypes);
  file.require_tensor("v.position_embd.weight", {w, int64_t(grid) * grid}, kFloatTypes);
  for (uint32_t l = 0; l < c.feature_layer; ++l) {
    for (const char* name : {"attn_q", "attn_k", "attn_v", "attn_out"}) {
      file.require_tensor(vision_layer_tensor(l, (std::string(name) + ".weight").c_str()), {w, w});
      file.require_tensor(vision_layer_tensor(l, (std::string(name) + ".bias").c_str()), {w},
                          kFloatTypes);
    }
    for (const char* name : {"ln1", "ln2"}) {
      file.require_tensor(vision_layer_tensor(l, (std::string(name) + ".weight").c_str()), {w},
                          kFloatTypes);
      file.require_tensor(vision_layer_tensor(l, (std::string(name) + ".bias").c_str()), {w},
                          kFloatTypes);
    }
    file.require_tensor(vision_layer_tensor(l, "ffn_up.weight"), {w, f});
    file.require_tensor(vision_layer_tensor(l, "ffn_up.bias"), {f}, kFloatTypes);
    file.require_tensor(vision_layer_tensor(l, "ffn_down.weight"), {f, w});
    file.require_tensor(vision_layer_tensor(l, "ffn_down.bias"), {w}, kFloatTypes);
  }
  const TensorInfo* mm0 = file.find_tensor("mm.0.weight");
  if (!mm0) throw Error(file.path() + ": missing tensor 'mm.0.weight'");
  if (mm0->shape.size() != 2 || mm0->shape[0] != w)
    throw Error(file.path() + ": tensor 'mm.0.weight' has shape " + shape_string(mm0->shape) +
                ", expected [" + std::to_string(w) + ", hidden]");
  c.projector_hidden = static_cast<uint32_t>(mm0->shape[1]);
  const int64_t h = c.projector_hidden, d = c.projection_dim;
  file.require_tensor("mm.0.bias", {h}, kFloatTypes);
  file.require_tensor("mm.2.weight", {h, d});
  file.require_tensor("mm.2.bias", {d}, kFloatTypes);
  require_finite_weights(file, kScannedAtLoadElements);
  return c;
}

TrainedDecoding read_trained_decoding(const GgufFile& file) {
  TrainedDecoding d;
  if (file.has_key(keys::kDriverConstrain))
    d.constrain_to_actions = file.get_bool(keys::kDriverConstrain);
  const auto chunk = [&file](const char* key) -> std::optional<int> {
    if (!file.has_key(key)) return std::nullopt;
    const int64_t value = file.get_integer(key);
    if (value < 1 || value > kMaxChunkActions)
      throw Error(file.path() + ": key '" + key + "' is " + std::to_string(value) +
                  ", expected 1.." + std::to_string(kMaxChunkActions) + " actions");
    return static_cast<int>(value);
  };
  d.min_chunk_actions = chunk(keys::kDriverMinChunk);
  d.max_chunk_actions = chunk(keys::kDriverMaxChunk);
  if (d.min_chunk_actions && d.max_chunk_actions && *d.min_chunk_actions > *d.max_chunk_actions)
    throw Error(file.path() + ": key '" + keys::kDriverMinChunk + "' (" +
                std::to_string(*d.min_chunk_actions) + ") exceeds '" + keys::kDriverMaxChunk +
                "' (" + std::to_string(*d.max_chunk_actions) + ")");
  return d;
}

void write_trained_decoding(GgufWriter& w, bool constrain_to_actions, int min_chunk_actions,
                            int max_chunk_actions) {
  w.set_bool(keys::kDriverConstrain, constrain_to_actions);
  w.set_u32(keys::kDriverMinChunk, static_cast<uint32_t>(min_chunk_actions));
  w.set_u32(keys::kDriverMaxChunk, static_cast<uint32_t>(max_chunk_actions));
}

void write_llm_config(GgufWriter& w, const LlmConfig& c) {
  w.set_string("general.architecture", "qwen2");
  w.set_u32(keys::kFormatVersion, 1);
  w.set_u32("qwen2.block_count", c.n_layer);
  w.set_u32("qwen2.context_length", c.n_ctx_train);
  w.set_u32("qwen2.embedding_length", c.n_embd);
  w.set_u32("qwen2.feed_forward_length", c.n_ff);
  w.set_u32("qwen2.attention.head_count", c.n_head);
  w.set_u32("qwen2.attention.head_count_kv", c.n_head_kv);
  w.set_f32("qwen2.rope.freq_base", c.rope_theta);  // llama.cpp's default is 1e4: always write it
  w.set_f32("qwen2.attention.layer_norm_rms_epsilon", c.rms_eps);
}

void write_vision_config(GgufWriter& w, const VisionConfig& c) {
  w.set_string("general.architecture", "clip");
  w.set_u32(keys::kFormatVersion, 1);
  w.set_bool("clip.has_vision_encoder", true);
  w.set_string("clip.projector_type", "mlp");
  w.set_bool("clip.use_gelu", true);  // mtmd's only GELU key is the tanh form
  w.set_u32("clip.vision.image_size", c.image_size);
  w.set_u32("clip.vision.patch_size", c.patch_size);
  w.set_u32("clip.vision.embedding_length", c.width);
  w.set_u32("clip.vision.feed_forward_length", c.n_ff);
  w.set_u32("clip.vision.block_count", c.n_layer_stored);
  w.set_u32("clip.vision.attention.head_count", c.n_head);
  w.set_f32("clip.vision.attention.layer_norm_epsilon", c.layer_norm_eps);
  w.set_u32("clip.vision.projection_dim", c.projection_dim);
  w.set_f32_array("clip.vision.image_mean", c.image_mean);
  w.set_f32_array("clip.vision.image_std", c.image_std);
  const int32_t mtmd_feature_layer[] = {static_cast<int32_t>(c.feature_layer)};
  gguf_set_arr_data(w.meta(), "clip.vision.feature_layer", GGUF_TYPE_INT32, mtmd_feature_layer, 1);
  w.set_u32(keys::kFeatureLayer, c.feature_layer);
  w.set_string(keys::kTowerGelu, c.tower_gelu);
  w.set_string(keys::kImageResize, c.resize);
  w.set_string(keys::kProjectorType, "mlp2x_gelu");
  w.set_string(keys::kProjectorGelu, c.projector_gelu);
  w.set_string(keys::kPoolingMode, c.pooling_mode);
  w.set_u32(keys::kPoolingGrid, c.pooled_grid);
}

std::string backbone_pair_mismatch(const std::string& llm_path, uint32_t n_embd,
                                   const std::string& vision_path, uint32_t projection_dim) {
  if (projection_dim == n_embd) return "";
  return vision_path + ": clip.vision.projection_dim: " + std::to_string(projection_dim) +
         " does not match the LLM's qwen2.embedding_length " + std::to_string(n_embd) + " (" +
         llm_path + ")";
}

}  // namespace edgevln::model
