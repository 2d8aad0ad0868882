// Synthetic backbones with the real Qwen2 tokenizer (random weights, or a structured vision
// tower), for tests, demos, benchmarks and training from scratch.
#pragma once

#include <cstdint>
#include <functional>
#include <string>

#include "ggml.h"

namespace edgevln::model {

struct SynthOptions {
  std::string preset = "tiny";  // tiny | micro | parity-small | parity-384 | streamvln-8b
  ggml_type ffn_type = GGML_TYPE_F16;
  ggml_type weight_type = GGML_TYPE_F16;  // every other matrix (norms and biases stay F32)
  uint64_t seed = 0;
  std::string out_dir;
  std::string vocab_path;  // Qwen2 tokenizer GGUF (required when write_llm)
  bool write_llm = true;
  bool write_vision = true;
  // Overrides of the preset's LLM depth, for mid-size benchmarks (0 = preset).
  uint32_t llm_layers = 0;
  uint32_t vision_layers = 0;  // likewise for the vision tower (stored = used)
  // Overrides the preset's image size (0 = preset), with StreamVLN's pooling of the larger patch
  // grid (ceil(grid / 2) per side): tiny at 224 runs 16x16 patches into 8x8 = 64 tokens per
  // frame. Random towers only.
  uint32_t vision_image_size = 0;
  // No output.weight: the LLM's output projection is its token embedding (as llama.cpp reads it).
  bool tied_output = false;
  // Standard deviation of the LLM's random matrices (uniform). 0.02 is GPT-2's choice for
  // inference tests; a model to be trained from scratch at small width learns faster from
  // about 1/sqrt(width), where attention is not uniform at the start.
  float llm_init_std = 0.02f;
  // The first KV group of every LLM layer starts attending to the latest ~kLocalSpan positions
  // (its query and key biases hold one constant in a slow RoPE frequency pair whose weights are
  // zero, so their product falls with distance whatever the tokens). A StreamVLN window's answer
  // then starts out reading the current frame, where uniform attention reads the average of
  // all the window's frames. See synth.cpp.
  bool llm_local_heads = false;
  // Standard deviation of the vision tower's position embedding (uniform); at 0.5 it is as
  // large as the patch content, and every frame's tokens share it.
  float vision_position_std = 0.5f;
  // Random: random tower and projector. Structured: each token holds its region's low spatial
  // frequencies per colour channel, linearly. Located: the same features, each token's in its
  // own slot of the row, so that an average over tokens keeps where each region is. See
  // synth.cpp. Neither of the latter has a random position embedding, so
  // vision_position_std applies to Random only.
  enum class VisionInit { Random, Structured, Located };
  VisionInit vision_init = VisionInit::Random;
};

struct SynthResult {
  std::string llm_path, vision_path;
  bool reused = false;  // the files already existed with the same recipe
};

using ProgressFn = std::function<void(const std::string& tensor, size_t done, size_t total)>;

SynthResult synthesize_backbone(const SynthOptions& options, const ProgressFn& progress = {});

}  // namespace edgevln::model
