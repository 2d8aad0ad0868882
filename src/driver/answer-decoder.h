// How a StreamVLN answer is decoded: greedy over the whole vocabulary, or greedy restricted to
// the answer grammar "<|im_start|>assistant\n" (min..max action tokens) "<|im_end|>". Both
// strategies of the driver pick every token through this class, so they agree.
#pragma once

#include <edgevln/edgevln.h>

#include <vector>

namespace edgevln::driver {

class AnswerDecoder {
 public:
  AnswerDecoder(const LanguageModel& llm, bool constrained, int min_actions, int max_actions);

  void begin();  // a new answer
  // The greedy choice among the allowed tokens. `logits` may be null while the decoder forces a
  // header token (see forced_header_tokens). A real choice lowers `*margin` to the lead of the
  // chosen logit over the best other allowed one, when given.
  int32_t select(const float* logits, float* margin = nullptr) const;
  void accept(int32_t token);
  bool is_stop(int32_t token) const;
  std::vector<int32_t> stop_tokens() const { return {end_, end_of_text_}; }

  const std::vector<int32_t>& header() const { return header_; }
  // How many leading header tokens are chosen without reading logits (all of them when
  // constrained: the grammar leaves no choice).
  size_t forced_header_tokens() const { return constrained_ ? header_.size() : 0; }
  int32_t end_token() const { return end_; }
  // Every token select() can choose from logits: the actions and <|im_end|> when constrained,
  // empty (the whole vocabulary) when not.
  std::vector<int32_t> choosable_tokens() const;
  // The token ids of a chunk, for drafting.
  std::vector<int32_t> chunk_tokens(const std::vector<Action>& chunk) const;

 private:
  bool constrained_;
  int min_actions_;
  int max_actions_;
  int vocab_;
  std::vector<int32_t> header_;
  std::vector<int32_t> action_ids_;  // indexed by Action code
  int32_t end_ = 0, end_of_text_ = 0;
  size_t header_done_ = 0;
  int actions_done_ = 0;
};

}  // namespace edgevln::driver
