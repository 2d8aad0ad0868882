#include "driver/margin-guard.h"

#include <algorithm>
#include <cmath>

#include "driver/streamvln-prompt.h"

namespace edgevln::driver {

void DecisionTrace::record(const float* row, int vocab, int32_t chosen) {
  std::vector<float> values;
  if (choosable_.empty()) {
    values.assign(row, row + vocab);
  } else {
    for (int32_t id : choosable_) values.push_back(row[id]);
  }
  logits_.push_back(std::move(values));
  chosen_.push_back(chosen);
}

float DecisionTrace::largest_difference(const DecisionTrace& other) const {
  float largest = 0.0f;
  for (size_t i = 0; i < logits_.size() && i < other.logits_.size(); ++i) {
    const auto& a = logits_[i];
    const auto& b = other.logits_[i];
    for (size_t k = 0; k < a.size() && k < b.size(); ++k)
      if (std::isfinite(a[k]) && std::isfinite(b[k]))
        largest = std::max(largest, std::fabs(a[k] - b[k]));
    if (chosen_[i] != other.chosen_[i]) break;  // later rows follow different tokens
  }
  return largest;
}

float probe_batch_variation(VisionEncoder& vision, LanguageModel& llm,
                            const AnswerDecoder& decoder) {
  const int side = vision.image_size();
  Image image{side, side, std::vector<uint8_t>(static_cast<size_t>(side) * side * 3)};
  for (int y = 0; y < side; ++y)
    for (int x = 0; x < side; ++x) {
      uint8_t* p = &image.rgb[(static_cast<size_t>(y) * side + x) * 3];
      p[0] = static_cast<uint8_t>(x * 255 / side);
      p[1] = static_cast<uint8_t>(y * 255 / side);
      p[2] = static_cast<uint8_t>(((x / 8 + y / 8) % 2) * 180);
    }
  const auto prompt = window_first_turn("Walk past the table and stop at the kitchen door.", false,
                                        {}, vision.encode(image), false);
  std::vector<int32_t> answer = decoder.header();
  const auto chunk =
      decoder.chunk_tokens({Action::Forward, Action::Forward, Action::TurnLeft, Action::Forward});
  answer.insert(answer.end(), chunk.begin(), chunk.end());
  answer.push_back(decoder.end_token());
  const size_t forced = decoder.forced_header_tokens();

  // The fast strategy's way: the answer drafted in the prompt's batch; and the same after the
  // first half of the opening text went in a batch of its own, as a prefix reused from another
  // instruction's window does (and a prefilled prefix).
  const auto opening = llm.tokenize(prompt.front().text);
  auto batched_rows = [&](size_t reused) {
    DecisionTrace trace(decoder.choosable_tokens());
    llm.truncate(0);
    const auto cut = opening.begin() + static_cast<std::ptrdiff_t>(reused);
    if (reused > 0) llm.append_tokens({opening.begin(), cut});
    std::vector<Segment> rest = prompt;
    rest.front() = Segment::from_tokens({cut, opening.end()});
    rest.push_back(Segment::from_tokens(answer));
    llm.append(rest, LogitRows{static_cast<int>(answer.size() - forced), 1});
    for (size_t k = forced; k < answer.size(); ++k)
      trace.record(llm.logit_row(static_cast<int>(k - forced)), llm.vocab_size(), answer[k]);
    return trace;
  };
  const DecisionTrace batched = batched_rows(0), split = batched_rows(opening.size() / 2);

  DecisionTrace alone(decoder.choosable_tokens());
  llm.truncate(0);
  llm.append(prompt);
  for (size_t k = 0; k < answer.size(); ++k) {
    if (k >= forced)
      alone.record(llm.logit_row(llm.logit_row_count() - 1), llm.vocab_size(), answer[k]);
    if (k + 1 < answer.size()) llm.append_tokens({answer[k]});
  }
  llm.truncate(0);
  return std::max(batched.largest_difference(alone), batched.largest_difference(split));
}

}  // namespace edgevln::driver
