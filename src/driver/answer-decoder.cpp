#include "driver/answer-decoder.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace edgevln::driver {

namespace {
int32_t single_token(const LanguageModel& llm, const char* text) {
  const auto ids = llm.tokenize(text);
  if (ids.size() != 1)
    throw Error(std::string("tokenizer: '") + text + "' is " + std::to_string(ids.size()) +
                " tokens, expected one (StreamVLN's action vocabulary)");
  return ids[0];
}
}  // namespace

AnswerDecoder::AnswerDecoder(const LanguageModel& llm, bool constrained, int min_actions,
                             int max_actions)
    : constrained_(constrained),
      min_actions_(std::max(1, min_actions)),
      max_actions_(std::max(min_actions_, max_actions)),
      vocab_(llm.vocab_size()) {
  header_ = llm.tokenize("<|im_start|>assistant\n");
  action_ids_ = {single_token(llm, "STOP"), single_token(llm, "\xE2\x86\x91"),
                 single_token(llm, "\xE2\x86\x90"), single_token(llm, "\xE2\x86\x92")};
  end_ = single_token(llm, "<|im_end|>");
  end_of_text_ = single_token(llm, "<|endoftext|>");
}

void AnswerDecoder::begin() {
  header_done_ = 0;
  actions_done_ = 0;
}

int32_t AnswerDecoder::select(const float* logits, float* margin) const {
  // The best allowed token and how far the runner-up is behind it.
  int32_t best = -1;
  float runner_up = -std::numeric_limits<float>::infinity();
  auto consider = [&](int32_t id) {
    if (best < 0 || logits[id] > logits[best]) {
      if (best >= 0) runner_up = logits[best];
      best = id;
    } else {
      runner_up = std::max(runner_up, logits[id]);
    }
  };
  if (!constrained_) {
    for (int32_t id = 0; id < vocab_; ++id) consider(id);
  } else {
    if (header_done_ < header_.size()) return header_[header_done_];
    if (actions_done_ >= max_actions_) return end_;
    for (int32_t id : action_ids_) consider(id);
    if (actions_done_ >= min_actions_) consider(end_);
  }
  // NaN compares false, so a NaN answer would pass as the first candidate.
  if (!std::isfinite(logits[best]))
    throw Error("language model: the logit of the chosen token is not finite: a weight or an "
                "input holds NaN or Inf (edgevln inspect --check-weights scans the files)");
  if (margin) *margin = std::min(*margin, logits[best] - runner_up);
  return best;
}

void AnswerDecoder::accept(int32_t token) {
  if (header_done_ < header_.size() && token == header_[header_done_]) {
    ++header_done_;
    return;
  }
  header_done_ = header_.size();
  if (std::find(action_ids_.begin(), action_ids_.end(), token) != action_ids_.end())
    ++actions_done_;
}

bool AnswerDecoder::is_stop(int32_t token) const {
  return token == end_ || token == end_of_text_;
}

std::vector<int32_t> AnswerDecoder::choosable_tokens() const {
  if (!constrained_) return {};
  std::vector<int32_t> ids = action_ids_;
  ids.push_back(end_);
  return ids;
}

std::vector<int32_t> AnswerDecoder::chunk_tokens(const std::vector<Action>& chunk) const {
  std::vector<int32_t> ids;
  for (Action a : chunk) ids.push_back(action_ids_[static_cast<size_t>(a)]);
  return ids;
}

}  // namespace edgevln::driver
