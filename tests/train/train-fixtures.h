// Shared fixtures of the trainer tests: the micro backbone with F32 weights (so that llama.cpp
// and the training graph run on identical numbers), procedural episodes in memory and
// StreamVLN-like synthetic sequences.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "common/splitmix64.h"
#include "eval/episode-generator.h"
#include "test-support.h"
#include "train/training-sequence.h"

namespace edgevln::test {

// `count` procedural episodes of `split`, in memory.
inline eval::EpisodeSet generated_episodes(const std::string& split, int count, uint64_t seed) {
  eval::EpisodesOptions g;
  g.split = split;
  g.count = count;
  g.seed = seed;
  g.progress = false;
  eval::GroundTruthMap gt;
  return eval::generate_episodes(g, &gt);
}

// ↑ ← → STOP <|im_end|>: what the answer grammar lets the driver emit.
inline const std::vector<int32_t> kAnswerTokens = {76286, 71858, 51018, 50669, 151645};

// With `vision` the pair (the micro tower projects to the LLM's 64), for closed-loop runs.
inline model::SynthResult micro_backbone(bool tied = false, bool vision = false) {
  model::SynthOptions options;
  options.vocab_path = test::qwen2_vocab();
  options.preset = "micro";
  options.seed = 5;
  options.weight_type = GGML_TYPE_F32;
  options.ffn_type = GGML_TYPE_F32;
  options.write_vision = vision;
  options.tied_output = tied;
  options.out_dir =
      scratch_dir(std::string(tied ? "micro-f32-tied" : "micro-f32") + (vision ? "-pair" : ""));
  return model::synthesize_backbone(options);
}

// `turns` turns of: prompt text, an image block, "<|im_start|>assistant\n", 4 answer actions
// and <|im_end|>. Labels sit at the rows that predict each answer token (teacher forcing).
inline train::TrainingSequence synthetic_sequence(uint64_t seed, int turns, int text_tokens,
                                                  int image_rows, int n_embd) {
  uint64_t state = seed * 0x9E3779B97F4A7C15ull + 1;
  auto next = [&](uint64_t n) { return static_cast<int32_t>(splitmix64(&state) % n); };
  train::TrainingSequence s;
  for (int turn = 0; turn < turns; ++turn) {
    s.tokens.push_back(151644);  // <|im_start|>
    for (int i = 0; i < text_tokens; ++i) s.tokens.push_back(next(20000));
    for (int r = 0; r < image_rows; ++r) {
      s.tokens.push_back(-1);
      for (int k = 0; k < n_embd; ++k)
        s.image_rows.push_back(0.05f * (static_cast<float>(next(2001)) / 1000.0f - 1.0f));
    }
    s.tokens.insert(s.tokens.end(), {151645, 151644, 77091, 198});  // end, "assistant\n"
    for (int a = 0; a < 5; ++a) {
      const int32_t answer = a == 4 ? 151645 : kAnswerTokens[static_cast<size_t>(next(4))];
      s.label_positions.push_back(static_cast<int>(s.tokens.size()) - 1);
      s.labels.push_back(answer);
      s.tokens.push_back(answer);
    }
  }
  return s;
}

}  // namespace edgevln::test
