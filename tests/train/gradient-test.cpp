// ggml's backward of the training graph against central finite differences of its forward,
// on every kind of parameter: attention (GQA K/V included), FFN, norms, embeddings, lm_head.
#include <edgevln/edgevln.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "train-fixtures.h"
#include "train/backbone-trainer.h"

using namespace edgevln;

namespace {

struct Probe {
  std::string tensor;
  int64_t rows_from, row_count, row_length;  // the region probed
};

}  // namespace

TEST(TrainingGraph, BackwardMatchesFiniteDifferences) {
  train::TrainerOptions options;
  options.threads = 1;
  options.candidates = test::kAnswerTokens;
  auto trainer = train::BackboneTrainer::create(test::micro_backbone().llm_path, options);
  const auto sequence = test::synthetic_sequence(3, 2, 6, 4, 64);
  const int64_t token = sequence.tokens[1];
  const std::vector<Probe> probes = {
      {"blk.0.attn_q.weight", 0, 64, 64},    {"blk.0.attn_k.weight", 0, 32, 64},
      {"blk.1.attn_v.weight", 0, 32, 64},    {"blk.1.attn_k.bias", 0, 1, 32},
      {"blk.0.attn_q.bias", 0, 1, 64},       {"blk.1.attn_output.weight", 0, 64, 64},
      {"blk.0.ffn_gate.weight", 0, 128, 64}, {"blk.1.ffn_up.weight", 0, 128, 64},
      {"blk.0.ffn_down.weight", 0, 64, 128}, {"blk.0.attn_norm.weight", 0, 1, 64},
      {"blk.1.ffn_norm.weight", 0, 1, 64},   {"output_norm.weight", 0, 1, 64},
      {"token_embd.weight", token, 1, 64},   {"output.weight", test::kAnswerTokens[2], 1, 64},
  };
  for (const auto& probe : probes) {
    // The largest-gradient entries of the region: finite differences resolve them best.
    std::vector<int64_t> region;
    for (int64_t r = 0; r < probe.row_count; ++r)
      for (int64_t k = 0; k < probe.row_length; k += 7)
        region.push_back((probe.rows_from + r) * probe.row_length + k);
    const auto grads = trainer->gradient(sequence, probe.tensor, region);
    size_t best = 0;
    for (size_t i = 1; i < grads.size(); ++i)
      if (std::fabs(grads[i]) > std::fabs(grads[best])) best = i;
    const int64_t index = region[best];
    float& w = trainer->weight(probe.tensor, index);
    const float original = w;
    const float h = 1e-2f * std::max(1.0f, std::fabs(original));
    w = original + h;
    const double up = trainer->forward(sequence).loss;
    w = original - h;
    const double down = trainer->forward(sequence).loss;
    w = original;
    const double numeric = (up - down) / (2.0 * double(h));
    const double analytic = grads[best];
    std::printf("%-26s [%6lld] backward %+.6e  finite-diff %+.6e\n", probe.tensor.c_str(),
                static_cast<long long>(index), analytic, numeric);
    EXPECT_GT(std::fabs(analytic), 1e-4) << probe.tensor << ": gradient too small to check";
    EXPECT_NEAR(analytic, numeric, 2e-2 * std::fabs(numeric) + 1e-5) << probe.tensor;
  }
}
