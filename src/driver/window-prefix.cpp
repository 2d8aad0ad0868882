#include "driver/window-prefix.h"

#include <algorithm>

#include "prune/voxel-pruner.h"

namespace edgevln::driver {

void WindowPrefix::begin(int sequence, std::vector<int32_t> opening, std::vector<int> memory_steps,
                         std::vector<size_t> run_ends) {
  clear();
  sequence_ = sequence;
  opening_ = std::move(opening);
  steps_ = std::move(memory_steps);
  run_ends_ = std::move(run_ends);
}

bool WindowPrefix::complete() const {
  return !empty() && opening_done_ == opening_.size() && runs_pruned_ == run_ends_.size() &&
         row_floats_done_ == rows_.size();
}

int WindowPrefix::extend(LanguageModel& llm, int arrived_before, const RunRows& rows_of,
                         const std::function<bool()>& yield) {
  if (empty()) throw Error("driver: no window prefix to extend");
  llm.use_sequence(sequence_);
  if (!emptied_) {
    llm.truncate(0);
    emptied_ = true;
  }
  int appended = 0;
  while (opening_done_ < opening_.size()) {
    const size_t n = std::min(opening_.size() - opening_done_, size_t{kPiecePositions});
    const auto begin = opening_.begin() + static_cast<std::ptrdiff_t>(opening_done_);
    llm.append({Segment::from_tokens(
        std::vector<int32_t>(begin, begin + static_cast<std::ptrdiff_t>(n)))});
    opening_done_ += n;
    appended += static_cast<int>(n);
    if (yield()) return appended;
  }
  const size_t dim = static_cast<size_t>(llm.embedding_dim());
  // rows_ ends where the run being appended ends: a run is pruned once the one before is in.
  while (true) {
    if (row_floats_done_ == rows_.size()) {
      if (runs_pruned_ == run_ends_.size()) break;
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
      prune::add_stats(prune_, stats);
      ++runs_pruned_;
      if (yield()) return appended;
      continue;
    }
    const size_t n = std::min(rows_.size() - row_floats_done_, kPiecePositions * dim);
    const auto begin = rows_.begin() + static_cast<std::ptrdiff_t>(row_floats_done_);
    llm.append({Segment::from_embeddings(
        std::vector<float>(begin, begin + static_cast<std::ptrdiff_t>(n)))});
    row_floats_done_ += n;
    appended += static_cast<int>(n / dim);
    if (yield()) return appended;
  }
  return appended;
}

}  // namespace edgevln::driver
