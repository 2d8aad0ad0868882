// The two GGUF files of a backbone (docs/file-formats.md): their keys, their tensor tables,
// and the validation every loader shares, so each mismatch is one error naming file and field.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "model/gguf-file.h"

namespace edgevln::model {

class GgufWriter;

namespace keys {
// EdgeVLN's own vision keys: what llama.cpp's mmproj convention cannot express.
inline constexpr const char* kFormatVersion = "edgevln.format_version";
inline constexpr const char* kFeatureLayer = "edgevln.vision.feature_layer";
inline constexpr const char* kTowerGelu = "edgevln.vision.gelu";
inline constexpr const char* kImageResize = "edgevln.vision.resize";
inline constexpr const char* kProjectorType = "edgevln.projector.type";
inline constexpr const char* kProjectorGelu = "edgevln.projector.gelu";
inline constexpr const char* kPoolingMode = "edgevln.pooling.mode";
inline constexpr const char* kPoolingGrid = "edgevln.pooling.grid";
// The answer decoding an LLM was trained to (edgevln train-backbone writes them): without it
// a small trained model's free greedy text is not an answer.
inline constexpr const char* kDriverConstrain = "edgevln.driver.constrain_to_actions";
inline constexpr const char* kDriverMinChunk = "edgevln.driver.min_chunk_actions";
inline constexpr const char* kDriverMaxChunk = "edgevln.driver.max_chunk_actions";
}  // namespace keys

struct LlmConfig {
  uint32_t n_layer = 0, n_embd = 0, n_ff = 0, n_head = 0, n_head_kv = 0, n_vocab = 0;
  uint32_t n_ctx_train = 0;
  float rms_eps = 0, rope_theta = 0;
};

// The string and normalisation fields start at StreamVLN's values, which are also what a file
// without the EdgeVLN key means.
struct VisionConfig {
  uint32_t image_size = 0, patch_size = 0, width = 0, n_ff = 0, n_head = 0;
  uint32_t n_layer_stored = 0, feature_layer = 0;  // layers run = feature_layer
  float layer_norm_eps = 0;
  std::vector<float> image_mean = {0.5f, 0.5f, 0.5f}, image_std = {0.5f, 0.5f, 0.5f};
  uint32_t projector_hidden = 0, projection_dim = 0;  // projector_hidden: mm.0's shape, no key
  uint32_t pooled_grid = 0;
  std::string tower_gelu = "tanh", projector_gelu = "erf", pooling_mode = "bilinear",
              resize = "bicubic";

  // The patch convolution (stride = kernel = patch) drops the remainder: 384/14 -> 27.
  uint32_t patch_grid() const { return image_size / patch_size; }
  // StreamVLN's 2x2 pooling: ceil(grid / 2), 27 -> 14.
  uint32_t default_pooled_grid() const { return (patch_grid() + 1) / 2; }
  uint32_t tokens_per_frame() const { return pooled_grid * pooled_grid; }
};

// The edgevln.driver.* keys of an LLM file; a field is empty where the file has no key (every
// file not written by train-backbone). Commands that run a driver take these as their
// defaults, and a flag on their command line overrides them.
struct TrainedDecoding {
  std::optional<bool> constrain_to_actions;
  std::optional<int> min_chunk_actions, max_chunk_actions;
};
// The longest chunk a key or flag may ask for (StreamVLN answers 4).
inline constexpr int kMaxChunkActions = 64;
// Validated: 1 <= min <= max <= kMaxChunkActions.
TrainedDecoding read_trained_decoding(const GgufFile& file);

// Reads and validates the metadata and every tensor's shape; throws edgevln::Error.
LlmConfig read_llm_config(const GgufFile& file);
VisionConfig read_vision_config(const GgufFile& file);

// Empty when the vision file's rows fit the LLM, else the error naming both files and fields.
std::string backbone_pair_mismatch(const std::string& llm_path, uint32_t n_embd,
                                   const std::string& vision_path, uint32_t projection_dim);

// The metadata keys read_*_config reads, for every writer of a backbone (convert, synth). The
// LLM's n_vocab is the tokenizer's length (copy_qwen2_tokenizer), not a key. The vision file
// also gets the mtmd keys that make llama.cpp run the same tower: clip.use_gelu (tanh GELU)
// and clip.vision.feature_layer = [feature_layer] (without it mtmd runs block_count - 1).
void write_llm_config(GgufWriter& writer, const LlmConfig& config);
void write_vision_config(GgufWriter& writer, const VisionConfig& config);
void write_trained_decoding(GgufWriter& writer, bool constrain_to_actions, int min_chunk_actions,
                            int max_chunk_actions);

// Tensor names, in one place for the writers and the readers.
std::string llm_layer_tensor(uint32_t layer, const char* suffix);
std::string vision_layer_tensor(uint32_t layer, const char* suffix);

// The part a tensor belongs to, for byte accounting: llm.ffn, llm.attention, llm.embeddings,
// llm.output, llm.norms, vision.tower, vision.projector.
std::string tensor_part(const std::string& name);

}  // namespace edgevln::model
