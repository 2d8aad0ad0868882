// `edgevln convert`: a StreamVLN (LLaVA-Video layout) Hugging Face checkpoint -> the backbone
// pair of docs/file-formats.md (llm.gguf + vision.gguf), streamed tensor by tensor.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "ggml.h"

namespace edgevln::convert {

// GGUF keys the converter adds (docs/conversion.md).
namespace keys {
inline constexpr const char* kRepetitionPenalty = "edgevln.generation.repetition_penalty";
inline constexpr const char* kTemperature = "edgevln.generation.temperature";
inline constexpr const char* kTopK = "edgevln.generation.top_k";
inline constexpr const char* kTopP = "edgevln.generation.top_p";
inline constexpr const char* kDoSample = "edgevln.generation.do_sample";
inline constexpr const char* kEosTokenIds = "edgevln.generation.eos_token_ids";
inline constexpr const char* kSource = "edgevln.convert.source";
}  // namespace keys

struct ConvertOptions {
  std::string hf_dir;
  std::string out_dir;
  ggml_type type = GGML_TYPE_F16;  // every matrix; norms and biases stay F32
  std::string vocab_path;          // Qwen2 tokenizer GGUF (required)
};

// One tensor of the plan: where it comes from and where it goes.
struct TensorMapping {
  std::string hf_name, gguf_name;
  std::string file;  // "llm" or "vision"
  std::vector<int64_t> hf_shape;  // PyTorch order, as config.json implies
  ggml_type type = GGML_TYPE_F32;
};

struct ConvertResult {
  std::string llm_path, vision_path;
  std::vector<TensorMapping> mapping;
  std::vector<std::string> dropped;   // checkpoint tensors deliberately not written
  std::vector<std::string> warnings;
  uint64_t llm_bytes = 0, vision_bytes = 0;
};

using ConvertProgress =
    std::function<void(const std::string& tensor, size_t done, size_t total)>;

// The HF -> GGUF plan for a checkpoint, validated (names, shapes, dtypes) without writing.
ConvertResult plan_conversion(const ConvertOptions& options);
ConvertResult convert_checkpoint(const ConvertOptions& options,
                                 const ConvertProgress& progress = {});

// Name mapping alone, for tests and cross-checks: "" when the HF name has no GGUF counterpart
// (also for vision layers >= feature_layer and post_layernorm).
std::string gguf_name_for(const std::string& hf_name, uint32_t vision_feature_layer);

}  // namespace edgevln::convert
