#include "driver/window-prefix.h"

#include <algorithm>

#include "prune/voxel-pruner.h"

namespace edgevln::driver {

void WindowPrefix::clear() {
  sequence_ = -1;
  emptied_ = false;
  opening_.clear();
  opening_done_ = false;
  steps_.clear();
  run_ends_.clear();
  runs_pruned_ = 0;
  rows_ = {};
  row_bytes_ = 0;
  row_floats_done_ = 0;
  prune_ = {};
}

void WindowPrefix::begin(int sequence, std::vector<int32_t> opening, std::vector<int> memory_steps,
                         std::vector<size_t> run_ends) {
  clear();
  sequence_ = sequence;
  opening_ = std::move(opening);
  steps_ = std::move(memory_steps);
  run_ends_ = std::move(run_ends);
}

int WindowPrefix::extend(LanguageModel& llm, int arrived_before, const RunRows& rows_of,
                         const std::function<bool()>& yield) {
  if (empty()) throw Error("driver: no window prefix to extend");
  llm.use_sequence(sequence_);
  int appended = 0;
  try {
    if (!emptied_) {
      llm.truncate(0);
      emptied_ = true;
    }
    if (!opening_done_) {
      appended += llm.append({Segment::from_tokens(opening_)}).tokens;
      opening_done_ = true;
      if (yield()) return appended;
    }
    const size_t dim = static_cast<size_t>(llm.embedding_dim());
    const size_t pass = static_cast<size_t>(llm.batch_size()) * dim;
    while (true) {
      const bool all_pruned = runs_pruned_ == run_ends_.size();
      const size_t final_floats = rows_.size() - row_floats_done_;
      if (final_floats >= pass || (all_pruned && final_floats > 0)) {
        const size_t n = std::min(final_floats, pass);
        const auto begin = rows_.begin() + static_cast<std::ptrdiff_t>(row_floats_done_);
        appended += llm.append({Segment::from_embeddings(std::vector<float>(
                                   begin, begin + static_cast<std::ptrdiff_t>(n)))})
                        .tokens;
        row_floats_done_ += n;
      } else {
        if (all_pruned) break;
        const size_t first = runs_pruned_ == 0 ? 0 : run_ends_[runs_pruned_ - 1];
        const size_t last = run_ends_[runs_pruned_];
        if (steps_[last - 1] >= arrived_before) break;  // its last frame is still to come
        PruneStats stats;
        const auto rows =
            rows_of(std::vector<int>(steps_.begin() + static_cast<std::ptrdiff_t>(first),
                                     steps_.begin() + static_cast<std::ptrdiff_t>(last)),
                    stats);
        if (rows.size() % dim != 0)
          throw Error("driver: a run of memory frames gave " + std::to_string(rows.size()) +
                      " floats, not rows of " + std::to_string(dim));
        rows_.insert(rows_.end(), rows.begin(), rows.end());
        row_bytes_ = rows_.size() * sizeof(float);
        prune::add_stats(prune_, stats);
        ++runs_pruned_;
      }
      if (yield()) return appended;
    }
  } catch (const Interrupted&) {  // the pass left the sequence as it was: it goes again later
  }
  return appended;
}

}  // namespace edgevln::driver
