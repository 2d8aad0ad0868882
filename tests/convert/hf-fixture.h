// A tiny StreamVLN-layout Hugging Face checkpoint written from C++ (real tensor names, real
// safetensors format, config.json, tokenizer and generation files), for the converter tests.
#pragma once

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace edgevln::test {

struct StFixtureTensor {
  std::string name, dtype = "BF16";
  std::vector<int64_t> shape;
  std::vector<uint8_t> data;
};

inline uint16_t bf16_of(float x) {  // truncation: the fixture defines its own bf16 values
  uint32_t bits;
  std::memcpy(&bits, &x, 4);
  return static_cast<uint16_t>(bits >> 16);
}

inline void write_safetensors(const std::string& path, const std::vector<StFixtureTensor>& ts) {
  nlohmann::json header = nlohmann::json::object();
  uint64_t offset = 0;
  for (const auto& t : ts) {
    header[t.name] = {{"dtype", t.dtype}, {"shape", t.shape}, {"data_offsets", {offset, offset + t.data.size()}}};
    offset += t.data.size();
  }
  header["__metadata__"] = {{"format", "pt"}};
  std::string text = header.dump();
  while (text.size() % 8) text += ' ';
  std::ofstream out(path, std::ios::binary);
  uint64_t n = text.size();
  for (int i = 0; i < 8; ++i) out.put(static_cast<char>((n >> (8 * i)) & 0xff));
  out << text;
  for (const auto& t : ts) out.write(reinterpret_cast<const char*>(t.data.data()), static_cast<std::streamsize>(t.data.size()));
}

struct HfFixture {
  uint32_t hidden = 8, ff = 16, layers = 2, heads = 2, kv_heads = 1, vocab = 152064;
  uint32_t v_hidden = 8, v_ff = 16, v_heads = 2, v_layers = 3, image = 28, patch = 14;
  uint32_t stored_vision_layers = 3;  // 3 = still holds the deleted last layer
  bool tied = false, lm_head = true, post_layernorm = true, generation = true, tokenizer = true;
  bool sharded = true;
  bool vocab_json = true;  // the 151k-entry vocab.json (slow to write); tokenizer_config alone otherwise
  std::string dtype = "BF16";
  std::vector<std::pair<int64_t, std::string>> added_tokens;  // beyond the base vocabulary
  // Edits applied to the tensor list before writing (tests of broken checkpoints).
  std::function<void(std::vector<StFixtureTensor>&)> edit;

  static float value(const std::string& name, size_t i) {
    uint64_t h = 1469598103934665603ull;
    for (unsigned char c : name) h = (h ^ c) * 1099511628211ull;
    h ^= i * 0x9E3779B97F4A7C15ull;
    h = (h ^ (h >> 29)) * 0xBF58476D1CE4E5B9ull;
    return static_cast<float>(static_cast<double>(h >> 11) * 0x1.0p-53 - 0.5) * 0.2f;
  }

  StFixtureTensor make(const std::string& name, std::vector<int64_t> shape) const {
    StFixtureTensor t{name, dtype, shape, {}};
    size_t n = 1;
    for (auto d : shape) n *= static_cast<size_t>(d);
    const size_t es = dtype == "F32" ? 4 : 2;
    t.data.resize(n * es);
    for (size_t i = 0; i < n; ++i) {
      const float v = value(name, i);
      if (es == 4) {
        std::memcpy(&t.data[i * 4], &v, 4);
      } else {
        const uint16_t b = bf16_of(v);
        std::memcpy(&t.data[i * 2], &b, 2);
      }
    }
    return t;
  }

  std::vector<StFixtureTensor> tensors() const {
    const int64_t e = hidden, f = ff, v = vocab, kv = e / heads * kv_heads, w = v_hidden,
                  vf = v_ff, g = image / patch;
    std::vector<StFixtureTensor> ts;
    ts.push_back(make("model.embed_tokens.weight", {v, e}));
    for (uint32_t l = 0; l < layers; ++l) {
      const std::string p = "model.layers." + std::to_string(l) + ".";
      ts.push_back(make(p + "input_layernorm.weight", {e}));
      ts.push_back(make(p + "self_attn.q_proj.weight", {e, e}));
      ts.push_back(make(p + "self_attn.q_proj.bias", {e}));
      ts.push_back(make(p + "self_attn.k_proj.weight", {kv, e}));
      ts.push_back(make(p + "self_attn.k_proj.bias", {kv}));
      ts.push_back(make(p + "self_attn.v_proj.weight", {kv, e}));
      ts.push_back(make(p + "self_attn.v_proj.bias", {kv}));
      ts.push_back(make(p + "self_attn.o_proj.weight", {e, e}));
      ts.push_back(make(p + "post_attention_layernorm.weight", {e}));
      ts.push_back(make(p + "mlp.gate_proj.weight", {f, e}));
      ts.push_back(make(p + "mlp.up_proj.weight", {f, e}));
      ts.push_back(make(p + "mlp.down_proj.weight", {e, f}));
    }
    ts.push_back(make("model.norm.weight", {e}));
    if (lm_head) ts.push_back(make("lm_head.weight", {v, e}));
    const std::string t = "model.vision_tower.vision_tower.vision_model.";
    ts.push_back(make(t + "embeddings.patch_embedding.weight", {w, 3, patch, patch}));
    ts.push_back(make(t + "embeddings.patch_embedding.bias", {w}));
    ts.push_back(make(t + "embeddings.position_embedding.weight", {g * g, w}));
    for (uint32_t l = 0; l < stored_vision_layers; ++l) {
      const std::string p = t + "encoder.layers." + std::to_string(l) + ".";
      for (const char* proj : {"q_proj", "k_proj", "v_proj", "out_proj"}) {
        ts.push_back(make(p + "self_attn." + proj + ".weight", {w, w}));
        ts.push_back(make(p + "self_attn." + proj + ".bias", {w}));
      }
      for (const char* norm : {"layer_norm1", "layer_norm2"}) {
        ts.push_back(make(p + norm + ".weight", {w}));
        ts.push_back(make(p + norm + ".bias", {w}));
      }
      ts.push_back(make(p + "mlp.fc1.weight", {vf, w}));
      ts.push_back(make(p + "mlp.fc1.bias", {vf}));
      ts.push_back(make(p + "mlp.fc2.weight", {w, vf}));
      ts.push_back(make(p + "mlp.fc2.bias", {w}));
    }
    if (post_layernorm) {
      ts.push_back(make(t + "post_layernorm.weight", {w}));
      ts.push_back(make(t + "post_layernorm.bias", {w}));
    }
    ts.push_back(make("model.mm_projector.0.weight", {e, w}));
    ts.push_back(make("model.mm_projector.0.bias", {e}));
    ts.push_back(make("model.mm_projector.2.weight", {e, e}));
    ts.push_back(make("model.mm_projector.2.bias", {e}));
    if (edit) edit(ts);
    return ts;
  }

  void write(const std::string& dir, const std::vector<std::string>& base_vocab) const {
    namespace fs = std::filesystem;
    fs::remove_all(dir);
    fs::create_directories(dir);
    nlohmann::json config = {
        {"architectures", {"StreamVLNForCausalLM"}}, {"model_type", "llava_qwen"},
        {"hidden_size", hidden}, {"intermediate_size", ff}, {"num_hidden_layers", layers},
        {"num_attention_heads", heads}, {"num_key_value_heads", kv_heads},
        {"vocab_size", vocab}, {"rms_norm_eps", 1e-6}, {"rope_theta", 1000000.0},
        {"max_position_embeddings", 32768}, {"hidden_act", "silu"},
        {"tie_word_embeddings", tied}, {"torch_dtype", dtype == "F32" ? "float32" : "bfloat16"},
        {"mm_projector_type", "mlp2x_gelu"}, {"mm_hidden_size", v_hidden},
        {"mm_vision_tower", "google/siglip-so400m-patch14-384"}, {"mm_vision_select_layer", -2},
        {"mm_spatial_pool_mode", "bilinear"}, {"rope_scaling", nullptr},
        {"vision_config",
         {{"hidden_size", v_hidden}, {"intermediate_size", v_ff}, {"num_attention_heads", v_heads},
          {"num_hidden_layers", v_layers}, {"image_size", image}, {"patch_size", patch},
          {"layer_norm_eps", 1e-6}, {"hidden_act", "gelu_pytorch_tanh"}}}};
    std::ofstream(dir + "/config.json") << config.dump(2);
    if (generation)
      std::ofstream(dir + "/generation_config.json")
          << nlohmann::json{{"do_sample", true}, {"eos_token_id", {151645, 151643}},
                            {"pad_token_id", 151643}, {"repetition_penalty", 1.05},
                            {"temperature", 0.7}, {"top_k", 20}, {"top_p", 0.8}}
                 .dump(2);
    if (tokenizer) {
      nlohmann::json vocab_map = nlohmann::json::object();
      if (vocab_json)
        for (size_t i = 0; i < base_vocab.size(); ++i) vocab_map[base_vocab[i]] = i;
      if (vocab_json) std::ofstream(dir + "/vocab.json") << vocab_map.dump();
      nlohmann::json decoder = nlohmann::json::object();
      for (const auto& [id, text] : added_tokens)
        decoder[std::to_string(id)] = {{"content", text}, {"special", true}};
      std::ofstream(dir + "/tokenizer_config.json")
          << nlohmann::json{{"added_tokens_decoder", decoder}, {"model_max_length", 32768}}.dump(2);
    }
    const auto ts = tensors();
    if (!sharded) {
      write_safetensors(dir + "/model.safetensors", ts);
      return;
    }
    std::vector<StFixtureTensor> a, b;
    nlohmann::json map = nlohmann::json::object();
    for (const auto& t : ts) {
      const bool first = t.name.find("vision_tower") == std::string::npos &&
                         t.name.find("mm_projector") == std::string::npos;
      (first ? a : b).push_back(t);
      map[t.name] = first ? "model-00001-of-00002.safetensors" : "model-00002-of-00002.safetensors";
    }
    write_safetensors(dir + "/model-00001-of-00002.safetensors", a);
    write_safetensors(dir + "/model-00002-of-00002.safetensors", b);
    std::ofstream(dir + "/model.safetensors.index.json")
        << nlohmann::json{{"metadata", {{"total_size", 0}}}, {"weight_map", map}}.dump(2);
  }
};

}  // namespace edgevln::test
