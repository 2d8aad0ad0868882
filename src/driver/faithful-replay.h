// The current window as the faithful strategy builds it in the KV cache, so that any decision
// can be redone exactly the way that strategy computes it (docs/driver.md, "The same actions at
// every size"). llama.cpp's CPU kernels are not batch-invariant: a row computed in a batch can
// differ from the same row computed alone, so a strategy that batches differently may pick
// another token where two logits nearly tie.
#pragma once

#include <edgevln/edgevln.h>

#include <cstdint>
#include <vector>

namespace edgevln::driver {

class FaithfulReplay {
 public:
  void clear() { turns_.clear(); }
  // A model call's prompt: the whole first turn for a window start, otherwise the later turn.
  void add_turn(std::vector<Segment> segments);
  // The answer the call settled on, every generated token, its stop token included.
  void set_answer(std::vector<int32_t> tokens);
  // Empties the cache and appends every turn before the last as the faithful strategy does:
  // each prompt in one append (the previous answer's stop token first), each answer token but
  // a final stop token on its own. Returns the last turn's prompt, for the caller to append and
  // decode.
  std::vector<Segment> rebuild(LanguageModel& llm, const std::vector<int32_t>& stop_tokens) const;
  size_t bytes() const;

 private:
  struct Turn {
    std::vector<Segment> segments;
    std::vector<int32_t> answer;
  };
  std::vector<Turn> turns_;
};

}  // namespace edgevln::driver
