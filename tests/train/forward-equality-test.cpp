// The training graph computes what llama.cpp computes: same weights, same positions (tokens
// and image rows, decoded by LanguageModel in several chunks), same logits and hidden states.
#include <edgevln/edgevln.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "train-fixtures.h"
#include "train/backbone-trainer.h"
#include "train/sequence-segments.h"

using namespace edgevln;

namespace {

// max |a - b| over max |b|: the error relative to the scale of the reference values.
double max_relative_error(const float* a, const float* b, size_t n) {
  double diff = 0, scale = 0;
  for (size_t i = 0; i < n; ++i) {
    diff = std::max(diff, std::fabs(double(a[i]) - double(b[i])));
    scale = std::max(scale, std::fabs(double(b[i])));
  }
  return diff / scale;
}

}  // namespace

TEST(TrainingGraph, MatchesLlamaCppLogitsAndHiddenStates) {
  const std::string path = test::micro_backbone().llm_path;
  auto sequence = test::synthetic_sequence(11, 3, 30, 16, 64);  // 3 turns, 171 positions
  const int n = static_cast<int>(sequence.tokens.size());
  // Logits at every position, over the whole vocabulary.
  sequence.label_positions.resize(static_cast<size_t>(n));
  for (int p = 0; p < n; ++p) sequence.label_positions[static_cast<size_t>(p)] = p;
  sequence.labels.assign(static_cast<size_t>(n), 0);

  train::TrainerOptions options;
  options.threads = 1;
  auto trainer = train::BackboneTrainer::create(path, options);
  const int layer = 1;
  const auto ours = trainer->forward(sequence, layer);
  ASSERT_EQ(ours.rows, n);
  ASSERT_EQ(ours.columns, 152064);

  LanguageModel::Options lm_options;
  lm_options.context = 512;
  lm_options.batch = 64;  // several decodes: later chunks attend to the KV cache
  lm_options.tap_layers = {layer};
  lm_options.exact_attention = true;
  RuntimeOptions runtime;
  runtime.threads = 1;
  auto llm = LanguageModel::load(path, lm_options, runtime);
  const auto prefill = llm->append(train::to_segments(sequence, 64, true), LogitRows{n, 0});
  ASSERT_EQ(llm->logit_row_count(), n);

  double logits_error = 0;
  for (int p = 0; p < n; ++p)
    logits_error = std::max(logits_error,
                            max_relative_error(ours.logits.data() + static_cast<size_t>(p) * 152064,
                                               llm->logit_row(p), 152064));
  // The tapped rows are the image positions, in order.
  std::vector<float> hidden;
  for (int p = 0; p < n; ++p)
    if (sequence.tokens[static_cast<size_t>(p)] == -1)
      hidden.insert(hidden.end(), ours.hidden.begin() + p * 64, ours.hidden.begin() + (p + 1) * 64);
  ASSERT_EQ(hidden.size(), prefill.tapped.at(0).size());
  const double hidden_error =
      max_relative_error(hidden.data(), prefill.tapped[0].data(), hidden.size());
  std::printf("max relative error vs llama.cpp: logits %.3g, hidden_states[%d] %.3g\n",
              logits_error, layer, hidden_error);
  EXPECT_LT(logits_error, 1e-5);
  EXPECT_LT(hidden_error, 1e-5);
}
