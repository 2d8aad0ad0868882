#include "convert/convert.h"

#include <edgevln/edgevln.h>

#include <algorithm>
#include <filesystem>
#include <map>
#include <regex>
#include <set>

#include "convert/hf-config.h"
#include "convert/safetensors.h"
#include "model/tokenizer-copy.h"
#include "gguf.h"
#include "model/backbone-format.h"
#include "model/gguf-file.h"
#include "model/gguf-writer.h"
#include "model/tensor-encode.h"

namespace fs = std::filesystem;

namespace edgevln::convert {

namespace {

const char* kTowerPrefix = "model.vision_tower.vision_tower.vision_model.";

std::string shape_text(const std::vector<int64_t>& shape) {
  std::string s = "[";
  for (size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + std::to_string(shape[i]);
  return s + "]";
}

// Tensors a StreamVLN checkpoint may hold that EdgeVLN does not use.
bool ignorable(const std::string& name) {
  static const std::regex pattern(
      R"(^(model\.vision_tower\.vision_tower\.vision_model\.(post_layernorm|head)\..*|)"
      R"(model\.image_newline|model\.vision_resampler\..*|)"
      R"(model\.layers\.\d+\.self_attn\.rotary_emb\.inv_freq)$)");
  return std::regex_match(name, pattern);
}

struct Plan {
  HfCheckpointConfig config;
  std::vector<TensorMapping> llm, vision;
  std::vector<std::string> dropped, warnings;
  std::map<int64_t, std::pair<std::string, bool>> extra_tokens;
  std::string vocab_path;
};

void add(std::vector<TensorMapping>& list, const std::string& hf, const std::string& gguf,
         const char* file, std::vector<int64_t> shape, ggml_type matrix_type) {
  const ggml_type type = shape.size() >= 2 ? matrix_type : GGML_TYPE_F32;
  list.push_back({hf, gguf, file, std::move(shape), type});
}

void plan_llm(Plan& p, ggml_type type) {
  const auto& c = p.config.llm;
  const int64_t e = c.hidden, f = c.ff, v = c.vocab, kv = e / c.heads * c.kv_heads;
  auto& l = p.llm;
  add(l, "model.embed_tokens.weight", "token_embd.weight", "llm", {v, e}, type);
  for (uint32_t i = 0; i < c.layers; ++i) {
    const std::string hf = "model.layers." + std::to_string(i) + ".";
    auto g = [&](const char* s) { return model::llm_layer_tensor(i, s); };
    add(l, hf + "input_layernorm.weight", g("attn_norm.weight"), "llm", {e}, type);
    add(l, hf + "self_attn.q_proj.weight", g("attn_q.weight"), "llm", {e, e}, type);
    add(l, hf + "self_attn.q_proj.bias", g("attn_q.bias"), "llm", {e}, type);
    add(l, hf + "self_attn.k_proj.weight", g("attn_k.weight"), "llm", {kv, e}, type);
    add(l, hf + "self_attn.k_proj.bias", g("attn_k.bias"), "llm", {kv}, type);
    add(l, hf + "self_attn.v_proj.weight", g("attn_v.weight"), "llm", {kv, e}, type);
    add(l, hf + "self_attn.v_proj.bias", g("attn_v.bias"), "llm", {kv}, type);
    add(l, hf + "self_attn.o_proj.weight", g("attn_output.weight"), "llm", {e, e}, type);
    add(l, hf + "post_attention_layernorm.weight", g("ffn_norm.weight"), "llm", {e}, type);
    add(l, hf + "mlp.gate_proj.weight", g("ffn_gate.weight"), "llm", {f, e}, type);
    add(l, hf + "mlp.up_proj.weight", g("ffn_up.weight"), "llm", {f, e}, type);
    add(l, hf + "mlp.down_proj.weight", g("ffn_down.weight"), "llm", {e, f}, type);
  }
  add(l, "model.norm.weight", "output_norm.weight", "llm", {e}, type);
  add(l, "lm_head.weight", "output.weight", "llm", {v, e}, type);
}

void plan_vision(Plan& p, ggml_type type) {
  const auto& c = p.config.vision;
  const int64_t w = c.hidden, f = c.ff, ps = c.patch_size, grid = c.image_size / c.patch_size;
  const int64_t h = p.config.projector_hidden, d = p.config.llm.hidden;
  const std::string t = kTowerPrefix;
  auto& l = p.vision;
  add(l, t + "embeddings.patch_embedding.weight", "v.patch_embd.weight", "vision", {w, 3, ps, ps},
      type);
  add(l, t + "embeddings.patch_embedding.bias", "v.patch_embd.bias", "vision", {w}, type);
  add(l, t + "embeddings.position_embedding.weight", "v.position_embd.weight", "vision",
      {grid * grid, w}, type);
  for (uint32_t i = 0; i < c.feature_layer; ++i) {
    const std::string hf = t + "encoder.layers." + std::to_string(i) + ".";
    auto g = [&](const std::string& s) { return model::vision_layer_tensor(i, s.c_str()); };
    const std::pair<const char*, const char*> square[] = {{"self_attn.q_proj", "attn_q"},
                                                          {"self_attn.k_proj", "attn_k"},
                                                          {"self_attn.v_proj", "attn_v"},
                                                          {"self_attn.out_proj", "attn_out"}};
    for (const auto& [from, to] : square) {
      add(l, hf + from + ".weight", g(std::string(to) + ".weight"), "vision", {w, w}, type);
      add(l, hf + from + ".bias", g(std::string(to) + ".bias"), "vision", {w}, type);
    }
    for (const auto& [from, to] : {std::pair<const char*, const char*>{"layer_norm1", "ln1"},
                                   {"layer_norm2", "ln2"}}) {
      add(l, hf + from + ".weight", g(std::string(to) + ".weight"), "vision", {w}, type);
      add(l, hf + from + ".bias", g(std::string(to) + ".bias"), "vision", {w}, type);
    }
    add(l, hf + "mlp.fc1.weight", g("ffn_up.weight"), "vision", {f, w}, type);
    add(l, hf + "mlp.fc1.bias", g("ffn_up.bias"), "vision", {f}, type);
    add(l, hf + "mlp.fc2.weight", g("ffn_down.weight"), "vision", {w, f}, type);
    add(l, hf + "mlp.fc2.bias", g("ffn_down.bias"), "vision", {w}, type);
  }
  add(l, "model.mm_projector.0.weight", "mm.0.weight", "vision", {h, w}, type);
  add(l, "model.mm_projector.0.bias", "mm.0.bias", "vision", {h}, type);
  add(l, "model.mm_projector.2.weight", "mm.2.weight", "vision", {d, h}, type);
  add(l, "model.mm_projector.2.bias", "mm.2.bias", "vision", {d}, type);
}

// The checkpoint's tokenizer files must agree with the Qwen2 GGUF the converter copies.
void check_tokenizer(Plan& p) {
  const HfTokenizer tok = read_checkpoint_tokenizer(p.config.dir);
  if (!tok.present) {
    p.warnings.push_back(p.config.dir +
                         ": no tokenizer files (vocab.json, tokenizer.json, tokenizer_config.json)"
                         "; the Qwen2 tokenizer of " + p.vocab_path + " is used unchecked");
    return;
  }
  model::GgufFile vocab(p.vocab_path);
  gguf_context* g = vocab.raw();
  const int64_t tokens_id = gguf_find_key(g, "tokenizer.ggml.tokens");
  if (tokens_id < 0) throw Error(p.vocab_path + ": missing key 'tokenizer.ggml.tokens'");
  const auto n_gguf = static_cast<int64_t>(gguf_get_arr_n(g, tokens_id));
  auto gguf_token = [&](int64_t id) {
    return std::string(gguf_get_arr_str(g, tokens_id, static_cast<size_t>(id)));
  };
  for (const auto& [id, text] : tok.base) {
    if (id < 0 || id >= n_gguf)
      throw Error(tok.vocab_file + ": token id " + std::to_string(id) + " ('" + text +
                  "') is outside the Qwen2 tokenizer of " + p.vocab_path + " (" +
                  std::to_string(n_gguf) + " tokens)");
    if (gguf_token(id) != text)
      throw Error(tok.vocab_file + ": token " + std::to_string(id) + " is '" + text + "', " +
                  p.vocab_path + " has '" + gguf_token(id) + "' (a different tokenizer)");
  }
  const std::string added_file = (fs::path(p.config.dir) / "tokenizer_config.json").string();
  for (const auto& [id, entry] : tok.added) {
    if (id >= static_cast<int64_t>(p.config.llm.vocab) || id < 0)
      throw Error(added_file + ": added token " + std::to_string(id) + " ('" + entry.first +
                  "') is outside config.json vocab_size " + std::to_string(p.config.llm.vocab));
    const bool placeholder = id < n_gguf && gguf_token(id) == "[PAD" + std::to_string(id) + "]";
    if (id < n_gguf && !placeholder) {
      if (gguf_token(id) != entry.first)
        throw Error(added_file + ": added token " + std::to_string(id) + " is '" + entry.first +
                    "', " + p.vocab_path + " has '" + gguf_token(id) + "'");
    } else {
      p.extra_tokens[id] = entry;
    }
  }
}

void check_tensor(const SafetensorsCheckpoint& ckpt, const TensorMapping& m,
                  const std::string& want_dtype) {
  const StTensor* t = ckpt.find(m.hf_name);
  if (!t)
    throw Error(ckpt.dir() + ": missing tensor '" + m.hf_name + "' (for " + m.gguf_name +
                "; checkpoint read from " + ckpt.describe_source() + ")");
  if (t->shape != m.hf_shape)
    throw Error(t->file + ": tensor '" + t->name + "' has shape " + shape_text(t->shape) +
                ", expected " + shape_text(m.hf_shape) + " from config.json");
  if (t->dtype == StDtype::Other)
    throw Error(t->file + ": tensor '" + t->name + "' has dtype " + t->dtype_name +
                ", expected BF16, F16 or F32");
  if (!want_dtype.empty() && t->dtype_name != want_dtype)
    throw Error(t->file + ": tensor '" + t->name + "' has dtype " + t->dtype_name +
                ", config.json torch_dtype says " + want_dtype);
}

Plan make_plan(const ConvertOptions& o, const SafetensorsCheckpoint& ckpt) {
  Plan p;
  p.config = read_checkpoint_config(o.hf_dir);
  p.warnings = p.config.warnings;
  p.vocab_path = model::required_vocab_path(o.vocab_path, "convert");
  if (!model::is_float_type(o.type))
    throw Error(std::string("convert: --type ") + ggml_type_name(o.type) +
                ": expected f16, bf16 or f32 (quantize afterwards with edgevln quantize)");
  plan_llm(p, o.type);
  plan_vision(p, o.type);
  // Untied head missing but tied embeddings declared: the head is the embedding table.
  if (!ckpt.find("lm_head.weight") && p.config.llm.tied_embeddings) {
    p.llm.back().hf_name = "model.embed_tokens.weight";
    p.warnings.push_back("lm_head.weight absent, tie_word_embeddings: output.weight copies "
                         "model.embed_tokens.weight");
  }
  const std::string want_dtype = dtype_for_torch_dtype(p.config.llm.torch_dtype);
  std::set<std::string> used;
  for (const auto* list : {&p.llm, &p.vision})
    for (const auto& m : *list) {
      check_tensor(ckpt, m, want_dtype);
      used.insert(m.hf_name);
    }
  // Every checkpoint tensor must be converted, known-unused, or a deleted tower layer.
  const std::regex tower_layer(std::string(R"(^model\.vision_tower\.vision_tower\.vision_model)"
                                           R"(\.encoder\.layers\.(\d+)\..*$)"));
  std::vector<std::string> unknown;
  for (const StTensor* t : ckpt.tensors()) {
    if (used.count(t->name)) continue;
    std::smatch m;
    if (std::regex_match(t->name, m, tower_layer) &&
        std::stoul(m[1].str()) >= p.config.vision.feature_layer) {
      if (std::stoul(m[1].str()) >= p.config.vision.layers)
        unknown.push_back(t->name + " (beyond the tower's " +
                          std::to_string(p.config.vision.layers) + " layers)");
      else
        p.dropped.push_back(t->name);
      continue;
    }
    if (ignorable(t->name)) {
      p.dropped.push_back(t->name);
      continue;
    }
    unknown.push_back(t->name);
  }
  if (!unknown.empty()) {
    std::string list;
    for (size_t i = 0; i < unknown.size() && i < 5; ++i) list += (i ? ", '" : "'") + unknown[i] + "'";
    const StTensor* first = ckpt.find(unknown[0].substr(0, unknown[0].find(' ')));
    throw Error((first ? first->file : ckpt.dir()) + ": " + std::to_string(unknown.size()) +
                " unknown tensor name(s) for a StreamVLN checkpoint: " + list +
                (unknown.size() > 5 ? ", ..." : ""));
  }
  if (!p.dropped.empty()) {
    size_t layers = 0;
    for (const auto& d : p.dropped) layers += d.find(".encoder.layers.") != std::string::npos;
    if (layers)
      p.warnings.push_back("dropped " + std::to_string(layers) +
                           " tensors of vision layers >= " +
                           std::to_string(p.config.vision.feature_layer) +
                           " (StreamVLN deletes the tower's last layer)");
  }
  check_tokenizer(p);
  return p;
}

model::LlmConfig llm_config(const HfCheckpointConfig& hf) {
  const auto& h = hf.llm;
  model::LlmConfig c;
  c.n_layer = h.layers;
  c.n_embd = h.hidden;
  c.n_ff = h.ff;
  c.n_head = h.heads;
  c.n_head_kv = h.kv_heads;
  c.n_vocab = h.vocab;
  c.n_ctx_train = h.context;
  c.rms_eps = h.rms_eps;
  c.rope_theta = h.rope_theta;
  return c;
}

// Only the layers StreamVLN runs are stored (plan_vision), so block_count = feature_layer.
model::VisionConfig vision_config(const HfCheckpointConfig& hf) {
  const auto& h = hf.vision;
  model::VisionConfig c;
  c.image_size = h.image_size;
  c.patch_size = h.patch_size;
  c.width = h.hidden;
  c.n_ff = h.ff;
  c.n_head = h.heads;
  c.n_layer_stored = h.feature_layer;
  c.feature_layer = h.feature_layer;
  c.layer_norm_eps = h.layer_norm_eps;
  c.projector_hidden = hf.projector_hidden;
  c.projection_dim = hf.llm.hidden;
  c.pooled_grid = c.default_pooled_grid();
  return c;
}

void set_generation_keys(model::GgufWriter& w, const HfGenerationConfig& g) {
  w.set_f32(keys::kRepetitionPenalty, g.repetition_penalty);
  if (g.temperature) w.set_f32(keys::kTemperature, *g.temperature);
  if (g.top_p) w.set_f32(keys::kTopP, *g.top_p);
  if (g.top_k) gguf_set_val_i32(w.meta(), keys::kTopK, *g.top_k);
  if (g.do_sample) w.set_bool(keys::kDoSample, *g.do_sample);
  if (!g.eos_token_ids.empty())
    gguf_set_arr_data(w.meta(), keys::kEosTokenIds, GGUF_TYPE_INT32, g.eos_token_ids.data(),
                      g.eos_token_ids.size());
}

std::vector<int64_t> ggml_shape(const std::vector<int64_t>& hf) {
  return std::vector<int64_t>(hf.rbegin(), hf.rend());
}

uint64_t write_file(const std::string& path, const Plan& p, const std::vector<TensorMapping>& list,
                    bool llm, const SafetensorsCheckpoint& ckpt, const std::string& name,
                    const ConvertProgress& progress, size_t& done, size_t total) {
  model::GgufWriter writer(path);
  if (llm) {
    model::copy_qwen2_tokenizer(writer, p.vocab_path, p.config.llm.vocab, p.extra_tokens);
    model::write_llm_config(writer, llm_config(p.config));
    writer.set_string("general.name", name);
    set_generation_keys(writer, p.config.generation);
  } else {
    model::write_vision_config(writer, vision_config(p.config));
    writer.set_string("general.name", name + "-vision");
  }
  writer.set_string(keys::kSource, p.config.dir);
  for (const auto& m : list) writer.declare_tensor(m.gguf_name, m.type, ggml_shape(m.hf_shape));
  writer.write_header();
  uint64_t bytes = 0;
  std::vector<float> rows;
  for (const auto& m : list) {
    const StTensor& t = *ckpt.find(m.hf_name);
    const int64_t n_per_row = t.row_length(), nrows = t.rows();
    const int64_t chunk = std::max<int64_t>(1, (int64_t(16) << 20) / std::max<int64_t>(1, n_per_row));
    writer.begin_tensor(m.gguf_name);
    for (int64_t r0 = 0; r0 < nrows; r0 += chunk) {
      const int64_t n = std::min(chunk, nrows - r0);
      rows.resize(static_cast<size_t>(n * n_per_row));
      ckpt.read_rows_f32(t, r0, n, rows.data());
      const auto encoded = model::encode_rows(m.type, rows.data(), n, n_per_row);
      writer.write_tensor_part(encoded.data(), encoded.size());
      bytes += encoded.size();
    }
    writer.end_tensor();
    if (progress) progress(m.gguf_name, ++done, total);
  }
  writer.finish();
  return bytes;
}

ConvertResult result_of(const Plan& p) {
  ConvertResult r;
  r.mapping = p.llm;
  r.mapping.insert(r.mapping.end(), p.vision.begin(), p.vision.end());
  r.dropped = p.dropped;
  r.warnings = p.warnings;
  return r;
}

}  // namespace

std::string gguf_name_for(const std::string& hf_name, uint32_t vision_feature_layer) {
  static const std::regex llm_layer(R"(^model\.layers\.(\d+)\.(.*)$)");
  static const std::regex tower_layer(
      R"(^model\.vision_tower\.vision_tower\.vision_model\.encoder\.layers\.(\d+)\.(.*)$)");
  static const std::map<std::string, std::string> llm_suffix = {
      {"input_layernorm.weight", "attn_norm.weight"},
      {"self_attn.q_proj.weight", "attn_q.weight"}, {"self_attn.q_proj.bias", "attn_q.bias"},
      {"self_attn.k_proj.weight", "attn_k.weight"}, {"self_attn.k_proj.bias", "attn_k.bias"},
      {"self_attn.v_proj.weight", "attn_v.weight"}, {"self_attn.v_proj.bias", "attn_v.bias"},
      {"self_attn.o_proj.weight", "attn_output.weight"},
      {"post_attention_layernorm.weight", "ffn_norm.weight"},
      {"mlp.gate_proj.weight", "ffn_gate.weight"}, {"mlp.up_proj.weight", "ffn_up.weight"},
      {"mlp.down_proj.weight", "ffn_down.weight"}};
  static const std::map<std::string, std::string> tower_suffix = {
      {"self_attn.q_proj.weight", "attn_q.weight"}, {"self_attn.q_proj.bias", "attn_q.bias"},
      {"self_attn.k_proj.weight", "attn_k.weight"}, {"self_attn.k_proj.bias", "attn_k.bias"},
      {"self_attn.v_proj.weight", "attn_v.weight"}, {"self_attn.v_proj.bias", "attn_v.bias"},
      {"self_attn.out_proj.weight", "attn_out.weight"},
      {"self_attn.out_proj.bias", "attn_out.bias"},
      {"layer_norm1.weight", "ln1.weight"}, {"layer_norm1.bias", "ln1.bias"},
      {"layer_norm2.weight", "ln2.weight"}, {"layer_norm2.bias", "ln2.bias"},
      {"mlp.fc1.weight", "ffn_up.weight"}, {"mlp.fc1.bias", "ffn_up.bias"},
      {"mlp.fc2.weight", "ffn_down.weight"}, {"mlp.fc2.bias", "ffn_down.bias"}};
  static const std::map<std::string, std::string> fixed = {
      {"model.embed_tokens.weight", "token_embd.weight"},
      {"model.norm.weight", "output_norm.weight"},
      {"lm_head.weight", "output.weight"},
      {"model.mm_projector.0.weight", "mm.0.weight"},
      {"model.mm_projector.0.bias", "mm.0.bias"},
      {"model.mm_projector.2.weight", "mm.2.weight"},
      {"model.mm_projector.2.bias", "mm.2.bias"},
      {std::string(kTowerPrefix) + "embeddings.patch_embedding.weight", "v.patch_embd.weight"},
      {std::string(kTowerPrefix) + "embeddings.patch_embedding.bias", "v.patch_embd.bias"},
      {std::string(kTowerPrefix) + "embeddings.position_embedding.weight",
       "v.position_embd.weight"}};
  if (auto it = fixed.find(hf_name); it != fixed.end()) return it->second;
  std::smatch m;
  if (std::regex_match(hf_name, m, llm_layer)) {
    auto it = llm_suffix.find(m[2].str());
    return it == llm_suffix.end() ? "" : "blk." + m[1].str() + "." + it->second;
  }
  if (std::regex_match(hf_name, m, tower_layer)) {
    if (std::stoul(m[1].str()) >= vision_feature_layer) return "";
    auto it = tower_suffix.find(m[2].str());
    return it == tower_suffix.end() ? "" : "v.blk." + m[1].str() + "." + it->second;
  }
  return "";
}

ConvertResult plan_conversion(const ConvertOptions& options) {
  SafetensorsCheckpoint ckpt(options.hf_dir);
  return result_of(make_plan(options, ckpt));
}

ConvertResult convert_checkpoint(const ConvertOptions& options, const ConvertProgress& progress) {
  if (options.out_dir.empty()) throw Error("convert: --out DIR is required");
  SafetensorsCheckpoint ckpt(options.hf_dir);
  const Plan p = make_plan(options, ckpt);
  ConvertResult r = result_of(p);
  fs::create_directories(options.out_dir);
  r.llm_path = (fs::path(options.out_dir) / "llm.gguf").string();
  r.vision_path = (fs::path(options.out_dir) / "vision.gguf").string();
  std::string name = fs::path(options.hf_dir).lexically_normal().filename().string();
  if (name.empty())
    name = fs::path(options.hf_dir).lexically_normal().parent_path().filename().string();
  const size_t total = p.llm.size() + p.vision.size();
  size_t done = 0;
  r.llm_bytes = write_file(r.llm_path, p, p.llm, true, ckpt, name, progress, done, total);
  r.vision_bytes =
      write_file(r.vision_path, p, p.vision, false, ckpt, name, progress, done, total);
  // The written pair must pass the loaders' own validation.
  model::read_llm_config(model::GgufFile(r.llm_path));
  model::read_vision_config(model::GgufFile(r.vision_path));
  return r;
}

}  // namespace edgevln::convert
