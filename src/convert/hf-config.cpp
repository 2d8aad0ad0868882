#include "convert/hf-config.h"

#include "common/file-kind.h"
#include <edgevln/edgevln.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <nlohmann/json.hpp>

namespace fs = std::filesystem;
using nlohmann::json;

namespace edgevln::convert {

namespace {

json read_json(const fs::path& path) {
  require_regular_input(path.string());
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) throw Error(path.string() + ": cannot open");
  std::string text;
  char buf[1 << 16];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) text.append(buf, n);
  std::fclose(f);
  try {
    return json::parse(text);
  } catch (const std::exception& e) {
    throw Error(path.string() + ": not valid JSON: " + e.what());
  }
}

uint32_t need_u32(const json& j, const char* key, const std::string& file) {
  if (!j.contains(key) || !j[key].is_number_integer() || j[key].get<int64_t>() <= 0)
    throw Error(file + ": field '" + key + "' is missing or not a positive integer");
  return j[key].get<uint32_t>();
}

template <typename T>
T value_or(const json& j, const char* key, T fallback) {
  if (!j.contains(key) || j[key].is_null()) return fallback;
  return j[key].get<T>();
}

// An integer field of type T: get<T> converts a float or an out-of-range number silently, and a
// float beyond T's range with undefined behaviour. Written as 20 or 20.0.
template <typename T>
T integer(const json& v, const std::string& where) {
  constexpr auto lo = std::numeric_limits<T>::min();
  constexpr auto hi = std::numeric_limits<T>::max();
  const bool fits = v.is_number_unsigned()
                        ? v.get<uint64_t>() <= static_cast<uint64_t>(hi)
                        : v.is_number_integer() && v.get<int64_t>() >= static_cast<int64_t>(lo) &&
                              v.get<int64_t>() <= static_cast<int64_t>(hi);
  if (fits) return v.get<T>();
  if (v.is_number_float()) {
    const double x = v.get<double>();
    if (x == std::floor(x) && x >= static_cast<double>(lo) && x < static_cast<double>(hi) + 1.0)
      return static_cast<T>(x);
  }
  throw Error(where + ": found " + v.dump().substr(0, 40) + ", expected an integer in " +
              std::to_string(lo) + ".." + std::to_string(hi));
}

}  // namespace

std::string dtype_for_torch_dtype(const std::string& t) {
  if (t == "bfloat16") return "BF16";
  if (t == "float16") return "F16";
  if (t == "float32") return "F32";
  return "";
}

HfCheckpointConfig read_checkpoint_config(const std::string& dir) {
  HfCheckpointConfig c;
  c.dir = dir;
  const fs::path config_path = fs::path(dir) / "config.json";
  if (!fs::exists(config_path)) throw Error(config_path.string() + ": missing (required)");
  const std::string file = config_path.string();
  const json j = read_json(config_path);
  try {
    auto& l = c.llm;
    l.hidden = need_u32(j, "hidden_size", file);
    l.ff = need_u32(j, "intermediate_size", file);
    l.layers = need_u32(j, "num_hidden_layers", file);
    l.heads = need_u32(j, "num_attention_heads", file);
    l.kv_heads = j.contains("num_key_value_heads") ? need_u32(j, "num_key_value_heads", file)
                                                   : l.heads;
    l.vocab = need_u32(j, "vocab_size", file);
    l.context = j.contains("max_position_embeddings") && !j["max_position_embeddings"].is_null()
                    ? integer<uint32_t>(j["max_position_embeddings"],
                                        file + ": field 'max_position_embeddings'")
                    : 32768;
    l.rms_eps = value_or<float>(j, "rms_norm_eps", 1e-6f);
    l.rope_theta = value_or<float>(j, "rope_theta", 1e4f);  // Hugging Face's Qwen2 default
    l.tied_embeddings = value_or<bool>(j, "tie_word_embeddings", false);
    l.torch_dtype = value_or<std::string>(j, "torch_dtype", "");
    if (!l.torch_dtype.empty() && dtype_for_torch_dtype(l.torch_dtype).empty())
      throw Error(file + ": field 'torch_dtype' is '" + l.torch_dtype +
                  "', expected bfloat16, float16 or float32");
    if (l.hidden % l.heads != 0 || l.heads % l.kv_heads != 0)
      throw Error(file + ": num_attention_heads " + std::to_string(l.heads) +
                  " / num_key_value_heads " + std::to_string(l.kv_heads) +
                  " do not divide hidden_size " + std::to_string(l.hidden));
    const std::string act = value_or<std::string>(j, "hidden_act", "silu");
    if (act != "silu") throw Error(file + ": field 'hidden_act' is '" + act + "', expected silu");
    if (j.contains("rope_scaling") && !j["rope_scaling"].is_null())
      c.warnings.push_back(file + ": 'rope_scaling' ignored (StreamVLN sets it to None)");
    if (l.rope_theta != 1e6f)
      c.warnings.push_back(file + ": rope_theta " + std::to_string(l.rope_theta) +
                           " (Qwen2-7B uses 1e6); written as found");

    const std::string projector = value_or<std::string>(j, "mm_projector_type", "mlp2x_gelu");
    if (projector != "mlp2x_gelu")
      throw Error(file + ": field 'mm_projector_type' is '" + projector +
                  "', expected mlp2x_gelu (StreamVLN)");
    const std::string pool = value_or<std::string>(j, "mm_spatial_pool_mode", "bilinear");
    if (pool != "bilinear")
      c.warnings.push_back(file + ": mm_spatial_pool_mode '" + pool +
                           "' ignored: StreamVLN's get_2dPool is bilinear");
    c.projector_hidden = l.hidden;

    auto& v = c.vision;
    if (j.contains("vision_config") && j["vision_config"].is_object()) {
      const json& vc = j["vision_config"];
      const std::string where = file + " vision_config";
      v.hidden = need_u32(vc, "hidden_size", where);
      v.ff = need_u32(vc, "intermediate_size", where);
      v.heads = need_u32(vc, "num_attention_heads", where);
      v.layers = need_u32(vc, "num_hidden_layers", where);
      v.image_size = need_u32(vc, "image_size", where);
      v.patch_size = need_u32(vc, "patch_size", where);
      v.layer_norm_eps = value_or<float>(vc, "layer_norm_eps", 1e-6f);
      const std::string vact = value_or<std::string>(vc, "hidden_act", "gelu_pytorch_tanh");
      if (vact != "gelu_pytorch_tanh")
        throw Error(where + ": field 'hidden_act' is '" + vact + "', expected gelu_pytorch_tanh");
      v.source = "config.json vision_config";
    } else {
      const std::string tower = value_or<std::string>(j, "mm_vision_tower", "");
      if (tower.find("siglip-so400m-patch14-384") == std::string::npos)
        throw Error(file + ": field 'mm_vision_tower' is '" + tower +
                    "': only siglip-so400m-patch14-384 is built in; add a 'vision_config' "
                    "object (hidden_size, intermediate_size, num_attention_heads, "
                    "num_hidden_layers, image_size, patch_size)");
      v.hidden = 1152, v.ff = 4304, v.heads = 16, v.layers = 27, v.image_size = 384,
      v.patch_size = 14, v.layer_norm_eps = 1e-6f;
      v.source = "built-in siglip-so400m-patch14-384 (from mm_vision_tower)";
    }
    if (v.layers < 2) throw Error(file + ": the vision tower needs at least 2 layers");
    v.feature_layer = v.layers - 1;  // StreamVLN: del encoder.layers[-1:], take hidden_states[-1]
    if (j.contains("mm_hidden_size") &&
        integer<uint32_t>(j["mm_hidden_size"], file + ": field 'mm_hidden_size'") != v.hidden)
      throw Error(file + ": field 'mm_hidden_size' is " +
                  std::to_string(j["mm_hidden_size"].get<uint32_t>()) +
                  ", expected the vision tower's hidden size " + std::to_string(v.hidden));
    if (v.hidden % v.heads != 0)
      throw Error(file + ": vision hidden_size is not divisible by num_attention_heads");
  } catch (const nlohmann::json::exception& e) {
    throw Error(file + ": unexpected field type: " + e.what());
  }

  const fs::path gen_path = fs::path(dir) / "generation_config.json";
  if (fs::exists(gen_path)) {
    const json g = read_json(gen_path);
    auto& gen = c.generation;
    gen.present = true;
    try {
      gen.repetition_penalty = value_or<float>(g, "repetition_penalty", 1.0f);
      if (g.contains("temperature") && g["temperature"].is_number())
        gen.temperature = g["temperature"].get<float>();
      if (g.contains("top_p") && g["top_p"].is_number()) gen.top_p = g["top_p"].get<float>();
      if (g.contains("top_k") && g["top_k"].is_number())
        gen.top_k = integer<int32_t>(g["top_k"], gen_path.string() + ": field 'top_k'");
      if (g.contains("do_sample") && g["do_sample"].is_boolean())
        gen.do_sample = g["do_sample"].get<bool>();
      if (g.contains("eos_token_id")) {
        const std::string where = gen_path.string() + ": field 'eos_token_id'";
        if (g["eos_token_id"].is_array()) {
          for (const json& id : g["eos_token_id"])
            gen.eos_token_ids.push_back(integer<int32_t>(id, where));
        } else if (g["eos_token_id"].is_number_integer()) {
          gen.eos_token_ids = {integer<int32_t>(g["eos_token_id"], where)};
        }
      }
    } catch (const nlohmann::json::exception& e) {
      throw Error(gen_path.string() + ": unexpected field type: " + e.what());
    }
    if (!(gen.repetition_penalty > 0))
      throw Error(gen_path.string() + ": field 'repetition_penalty' must be > 0");
  } else {
    c.warnings.push_back(gen_path.string() + ": absent; repetition_penalty 1.0 recorded");
  }
  return c;
}

HfTokenizer read_checkpoint_tokenizer(const std::string& dir) {
  HfTokenizer t;
  const fs::path vocab_json = fs::path(dir) / "vocab.json";
  const fs::path tokenizer_json = fs::path(dir) / "tokenizer.json";
  const fs::path config_json = fs::path(dir) / "tokenizer_config.json";
  try {
    if (fs::exists(vocab_json)) {
      t.vocab_file = vocab_json.string();
      const json v = read_json(vocab_json);
      for (auto it = v.begin(); it != v.end(); ++it)
        t.base[integer<int64_t>(*it, t.vocab_file + ": '" + it.key() + "'")] = it.key();
    }
    if (fs::exists(tokenizer_json)) {
      const json tj = read_json(tokenizer_json);
      if (t.base.empty() && tj.contains("model") && tj["model"].contains("vocab")) {
        t.vocab_file = tokenizer_json.string();
        for (auto it = tj["model"]["vocab"].begin(); it != tj["model"]["vocab"].end(); ++it)
          t.base[integer<int64_t>(*it, t.vocab_file + ": model.vocab '" + it.key() + "'")] =
              it.key();
      }
      if (tj.contains("added_tokens"))
        for (const auto& a : tj["added_tokens"])
          t.added[integer<int64_t>(a.at("id"), tokenizer_json.string() + ": added_tokens id")] = {
              a.at("content").get<std::string>(), value_or<bool>(a, "special", false)};
    }
    if (fs::exists(config_json)) {
      const json cj = read_json(config_json);
      if (cj.contains("added_tokens_decoder"))
        for (auto it = cj["added_tokens_decoder"].begin(); it != cj["added_tokens_decoder"].end();
             ++it)
          t.added[std::stoll(it.key())] = {it->at("content").get<std::string>(),
                                           value_or<bool>(*it, "special", false)};
    }
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    throw Error(dir + ": tokenizer files: unexpected content: " + e.what());
  }
  t.present = !t.base.empty() || !t.added.empty();
  return t;
}

}  // namespace edgevln::convert
