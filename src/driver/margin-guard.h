// The bound below which a fast or pipelined decision is redone the faithful way
// (DriverOptions::redo_margin). A greedy choice can only flip where the chosen logit leads the
// runner-up by less than the two logits can move, and each moves by at most the largest
// difference between a row computed in a batch and the same row computed alone.
#pragma once

#include <edgevln/edgevln.h>

#include <cstdint>
#include <vector>

#include "driver/answer-decoder.h"

namespace edgevln::driver {

// The redo bound per unit of measured difference: 2 because a margin is the difference of two
// logits, 2 again as headroom over one measurement.
constexpr float kRedoMarginPerDifference = 4.0f;

// The logits each greedy choice of one answer read (the choosable tokens only), and the choices.
class DecisionTrace {
 public:
  explicit DecisionTrace(std::vector<int32_t> choosable) : choosable_(std::move(choosable)) {}
  void record(const float* row, int vocab, int32_t chosen);
  // The largest absolute difference over the decisions both traces made after the same tokens.
  float largest_difference(const DecisionTrace& other) const;

 private:
  std::vector<int32_t> choosable_;  // empty: the whole vocabulary
  std::vector<int32_t> chosen_;
  std::vector<std::vector<float>> logits_;
};

// The largest difference between the rows the fast strategy verifies in one batch and the same
// rows decoded one by one, or verified after half of the prompt's opening text was appended in
// a batch of its own (a reused or prefilled prefix), on a probe turn (a synthetic frame, a
// 4-action answer). Leaves the cache empty.
float probe_batch_variation(VisionEncoder& vision, LanguageModel& llm,
                            const AnswerDecoder& decoder);

}  // namespace edgevln::driver
