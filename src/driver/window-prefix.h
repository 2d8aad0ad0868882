// The next window's prefix — its opening text, then its memory frames' pruned rows — built on
// an LLM sequence of its own while the open window goes on (the pipelined strategy).
//
// It is decoded in exactly the forward passes the faithful strategy decodes it in: the opening
// text as one segment, the memory block in runs of LanguageModel::batch_size() rows from its
// start. So the sequence holds the faithful strategy's values, bit for bit, whoever appended a
// pass (the worker or the call) and whenever. Memory frames become final run by run
// (prune::independent_runs): a run is pruned once its last frame has arrived, and a pass is
// appended once all its rows are final. An interrupted pass (LanguageModel::set_interrupt) is
// appended again later.
#pragma once

#include <edgevln/edgevln.h>

#include <atomic>
#include <functional>
#include <vector>

namespace edgevln::driver {

class WindowPrefix {
 public:
  // The pruned rows (rows x embedding_dim) of one run of memory frames, and what pruning did.
  using RunRows = std::function<std::vector<float>(const std::vector<int>& steps, PruneStats&)>;

  // Starts over, on `sequence`, for a window opening with these tokens and re-injecting the
  // frames of `memory_steps` (time order), which prune in runs ending at `run_ends`. The
  // sequence is emptied by the first extend().
  void begin(int sequence, std::vector<int32_t> opening, std::vector<int> memory_steps,
             std::vector<size_t> run_ends);
  void clear();
  bool empty() const { return sequence_ < 0; }
  bool is_for(const std::vector<int32_t>& opening, const std::vector<int>& memory_steps) const {
    return !empty() && opening == opening_ && memory_steps == steps_;
  }

  // Appends, pass by pass, what is final once every frame before step `arrived_before` has
  // arrived; returns after a pass (or a run's pruning) for which `yield` says so, or when a pass
  // is interrupted. Returns the positions appended. Leaves `llm` on this prefix's sequence.
  int extend(LanguageModel& llm, int arrived_before, const RunRows& rows_of,
             const std::function<bool()>& yield);

  int sequence() const { return sequence_; }

  const PruneStats& prune() const { return prune_; }
  // The bytes of the pruned memory rows held; safe to read while another thread extends.
  size_t row_bytes() const { return row_bytes_; }

 private:
  int sequence_ = -1;
  bool emptied_ = false;
  std::vector<int32_t> opening_;
  bool opening_done_ = false;
  std::vector<int> steps_;
  std::vector<size_t> run_ends_;
  size_t runs_pruned_ = 0;  // runs whose rows are in rows_
  std::vector<float> rows_;
  std::atomic<size_t> row_bytes_{0};  // rows_'s, for a reader on another thread
  size_t row_floats_done_ = 0;        // of rows_, in the cache
  PruneStats prune_;
};

}  // namespace edgevln::driver
