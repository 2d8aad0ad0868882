// What EdgeVLN reads from a StreamVLN (LLaVA-Video layout) checkpoint's JSON files:
// config.json (Qwen2 LLM + projector + vision tower), generation_config.json and the
// tokenizer files. Missing optional files give defaults and a warning.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "convert/safetensors.h"

namespace edgevln::convert {

struct HfLlmConfig {
  uint32_t hidden = 0, ff = 0, layers = 0, heads = 0, kv_heads = 0, vocab = 0, context = 32768;
  float rms_eps = 1e-6f, rope_theta = 1e4f;
  bool tied_embeddings = false;
  std::string torch_dtype;  // "bfloat16", "float16", "float32" or empty
};

struct HfVisionConfig {
  uint32_t image_size = 0, patch_size = 0, hidden = 0, ff = 0, heads = 0;
  uint32_t layers = 0;         // num_hidden_layers of the tower as published (27 for so400m)
  uint32_t feature_layer = 0;  // layers StreamVLN runs: layers - 1 (it deletes the last)
  float layer_norm_eps = 1e-6f;
  std::string source;  // "config.json vision_config" or "built-in siglip-so400m-patch14-384"
};

struct HfGenerationConfig {
  bool present = false;
  float repetition_penalty = 1.0f;
  std::optional<float> temperature, top_p;
  std::optional<int32_t> top_k;
  std::optional<bool> do_sample;
  std::vector<int32_t> eos_token_ids;
};

struct HfCheckpointConfig {
  std::string dir;
  HfLlmConfig llm;
  HfVisionConfig vision;
  uint32_t projector_hidden = 0;  // = llm.hidden for mlp2x_gelu
  HfGenerationConfig generation;
  std::vector<std::string> warnings;
};

// Reads config.json (required) and generation_config.json (optional); throws edgevln::Error
// naming the file and the field.
HfCheckpointConfig read_checkpoint_config(const std::string& dir);

// The tokenizer files' view: base vocabulary (vocab.json or tokenizer.json's model.vocab) and
// added tokens (tokenizer_config.json's added_tokens_decoder or tokenizer.json's added_tokens).
struct HfTokenizer {
  bool present = false;
  std::string vocab_file;          // where the base vocabulary came from
  std::map<int64_t, std::string> base;     // id -> token (byte-level BPE text)
  std::map<int64_t, std::pair<std::string, bool>> added;  // id -> (content, special)
};
HfTokenizer read_checkpoint_tokenizer(const std::string& dir);

std::string dtype_for_torch_dtype(const std::string& torch_dtype);  // "bfloat16" -> "BF16"

}  // namespace edgevln::convert
