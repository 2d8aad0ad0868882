#include "driver/faithful-replay.h"

#include <algorithm>

namespace edgevln::driver {

namespace {
bool ends_in_stop(const std::vector<int32_t>& answer, const std::vector<int32_t>& stop_tokens) {
  return !answer.empty() &&
         std::find(stop_tokens.begin(), stop_tokens.end(), answer.back()) != stop_tokens.end();
}
}  // namespace

void FaithfulReplay::add_turn(std::vector<Segment> segments) {
  turns_.push_back(Turn{std::move(segments), {}});
}

void FaithfulReplay::set_answer(std::vector<int32_t> tokens) {
  if (turns_.empty()) throw Error("driver: an answer without its turn");
  turns_.back().answer = std::move(tokens);
}

std::vector<Segment> FaithfulReplay::rebuild(LanguageModel& llm,
                                             const std::vector<int32_t>& stop_tokens) const {
  if (turns_.empty()) throw Error("driver: nothing to redo");
  llm.truncate(0);
  for (size_t i = 0;; ++i) {
    std::vector<Segment> segments = turns_[i].segments;
    if (i > 0 && ends_in_stop(turns_[i - 1].answer, stop_tokens))
      segments.insert(segments.begin(), Segment::from_tokens({turns_[i - 1].answer.back()}));
    if (i + 1 == turns_.size()) return segments;
    llm.append(segments);
    const auto& answer = turns_[i].answer;
    const size_t cached = answer.size() - (ends_in_stop(answer, stop_tokens) ? 1 : 0);
    for (size_t k = 0; k < cached; ++k) llm.append_tokens({answer[k]});
  }
}

size_t FaithfulReplay::bytes() const {
  size_t total = 0;
  for (const auto& turn : turns_)
    for (const auto& s : turn.segments) total += s.embeddings.size() * sizeof(float);
  return total;
}

}  // namespace edgevln::driver
