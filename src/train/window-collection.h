// Rolls episodes out in the embedded simulator with the expert or the driver (RolloutRecorder)
// and turns each into its window sequences (WindowSequenceBuilder): the data of one training
// round, of the held-out set, and of the benchmarks that score trained models on expert windows.
#pragma once

#include <edgevln/edgevln.h>

#include <cstddef>
#include <string>
#include <vector>

#include "eval/episode.h"
#include "eval/evaluator.h"
#include "train/rollout-recorder.h"
#include "train/training-sequence.h"
#include "train/window-sequences.h"

namespace edgevln::train {

struct CollectionStats {
  int episodes = 0, successes = 0;
  int takeovers = 0;        // episodes in which the expert took over from the driver
  int64_t noisy_steps = 0;  // expert steps that executed another action (ExpertOptions::noise)
  size_t steps = 0, windows = 0, labels = 0;
};

// `student` null: the expert drives. Appends the sequences to `out`; `label` names the
// progress bar, shown when `progress`.
CollectionStats collect_windows(const std::vector<eval::Episode>& episodes, VisionEncoder& vision,
                                Driver* student, const ExpertOptions& expert,
                                const WindowSequenceBuilder& builder,
                                const eval::EvalOptions& rollout, const std::string& label,
                                bool progress, std::vector<TrainingSequence>* out);

}  // namespace edgevln::train
