// Trainer checkpoints: a GGUF (written atomically by GgufWriter) holding every weight and its
// two AdamW moments as F32, and the counters that place the run in its schedule.
#pragma once

#include <cstdint>
#include <map>
#include <string>

#include "train/adamw.h"

namespace edgevln::train {

// Where a run stands. Epoch orders derive from (seed, epoch), so these counters are the whole
// random state. The running sums are those of the epoch in progress.
struct TrainingCounters {
  uint64_t seed = 0;
  int64_t step = 0;
  int64_t epoch = 0;
  int64_t epoch_position = 0;  // sequences of the current epoch already trained
  int64_t epoch_size = 0;      // sequences in that epoch (0 when none is in progress)
  double epoch_loss_sum = 0;   // sum over its label rows of the cross-entropy
  int64_t epoch_labels = 0, epoch_correct = 0;
};

// Which trainer wrote a checkpoint (edgevln.checkpoint.kind): one cannot resume another's.
inline constexpr const char* kBackboneCheckpoint = "backbone-trainer-v1";
// Numbers a trainer keeps beside the counters (edgevln.checkpoint.extra.<name>, f64).
using CheckpointExtras = std::map<std::string, double>;

// Tensors: "<weight>", "<weight>.adam_m", "<weight>.adam_v" for every parameter.
void save_checkpoint(const std::string& path, const AdamW& optimizer,
                     const TrainingCounters& counters,
                     const std::string& kind = kBackboneCheckpoint,
                     const CheckpointExtras& extras = {});
// Checks the kind and every tensor's name and shape against the optimizer's parameters; fills
// each key already in `extras` from the file.
TrainingCounters load_checkpoint(const std::string& path, AdamW& optimizer,
                                 const std::string& kind = kBackboneCheckpoint,
                                 CheckpointExtras* extras = nullptr);

}  // namespace edgevln::train
