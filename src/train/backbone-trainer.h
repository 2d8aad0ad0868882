// Imitation training of the backbone's Qwen2 LLM (and, as an option, the vision projector and
// the last tower layers with it): the forward
// of src/train/training-graph.h on ggml's CPU backend, its ggml backward, AdamW on the host,
// resumable checkpoints and export to an LLM GGUF that LanguageModel loads (and, with the
// vision side, a vision GGUF that VisionEncoder loads).
//
//   auto trainer = BackboneTrainer::create("llm.gguf", options);
//   for (int e = 0; e < epochs; ++e) trainer->train_epoch(train_set, progress);
//   trainer->evaluate(held_out);
//   trainer->export_gguf("trained.gguf");
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "model/backbone-format.h"
#include "train/adamw.h"
#include "train/llm-export.h"
#include "train/training-sequence.h"

namespace edgevln::train {

struct TrainerOptions {
  AdamWOptions optimizer;
  int accumulation = 1;  // sequences whose mean gradient makes one optimizer step
  uint64_t seed = 0;     // the order of each epoch: a shuffle seeded by (seed, epoch)
  int threads = 0;       // ggml CPU threads; 0 = all. Bit-identical runs need the same count.
  // The softmax and cross-entropy run over these tokens only (the driver's answer grammar
  // allows nothing else); accuracy is the argmax among them. Empty = the whole vocabulary.
  std::vector<int32_t> candidates;
  // Each keyframe label (TrainingSequence::keyframes) counts this many times in the training
  // loss (keyframe-focused behaviour cloning); 1 = every label alike. Statistics are unweighted.
  int keyframe_weight = 1;
  // A vision GGUF whose projector trains with the LLM, from the LLM's loss: each sequence's
  // image rows are then computed from its frames' recorded tower states
  // (TrainingSequence::frames, image_sources) with the projector as it stands, and the rows'
  // gradients flow back through the pooling into the projector. Empty: the rows are fixed.
  std::string projector_vision;
  // With projector_vision: the last tower layers that train too (0: the tower stays frozen).
  // The sequences' frames must then hold the hidden state entering the first of them
  // (TrainingSequence::frames_layer = feature_layer - tower_layers).
  int tower_layers = 0;
};

struct EpochStats {
  int64_t epoch = 0;  // index of the epoch (train_epoch) or -1 (evaluate)
  int sequences = 0;
  int64_t labels = 0;
  double mean_loss = 0;  // cross-entropy per label row
  double accuracy = 0;   // label rows whose argmax is the label
  int64_t steps = 0;     // optimizer steps taken so far in the run
  // evaluate() only: the keyframe labels among them and the accuracy on those.
  int64_t keyframe_labels = 0;
  double keyframe_accuracy = 0;
};

struct TrainProgress {
  int64_t epoch = 0;
  int done = 0, total = 0;  // sequences of this epoch
  double mean_loss = 0;     // over the epoch's label rows so far
  int64_t step = 0;
  bool step_taken = false;  // an optimizer step just ended: a checkpoint may be saved now
};
using TrainProgressFn = std::function<void(const TrainProgress&)>;

struct ForwardResult {
  int rows = 0, columns = 0;  // label rows x (candidates or vocabulary)
  std::vector<float> logits;
  float loss = 0;                 // the training objective (keyframes weighted)
  std::vector<float> hidden;      // positions x n_embd: Hugging Face hidden_states[layer]
  std::vector<float> image_rows;  // the rows fed at the image positions, in position order
};

class BackboneTrainer {
 public:
  static std::unique_ptr<BackboneTrainer> create(const std::string& init_gguf,
                                                 const TrainerOptions& options);
  virtual ~BackboneTrainer() = default;

  virtual const model::LlmConfig& config() const = 0;
  virtual int64_t step() const = 0;
  virtual int64_t epoch() const = 0;  // epochs completed

  // One epoch over `sequences` in this epoch's shuffled order; continues a resumed epoch from
  // where its checkpoint was saved. The last optimizer step of an epoch may average fewer than
  // `accumulation` sequences.
  virtual EpochStats train_epoch(const std::vector<TrainingSequence>& sequences,
                                 const TrainProgressFn& progress = {}) = 0;
  // Loss and accuracy without training.
  virtual EpochStats evaluate(const std::vector<TrainingSequence>& sequences) = 0;
  // Logits at the label rows and, for layer in 1..n_layer, the residual stream after that
  // many layers at every position (for checks against llama.cpp).
  virtual ForwardResult forward(const TrainingSequence& sequence, int layer = -1) = 0;
  // The gradient of one sequence's loss at the given flat indices of a weight tensor (for
  // gradient checks); needs no gradient pending and leaves none.
  virtual std::vector<float> gradient(const TrainingSequence& sequence, const std::string& tensor,
                                      const std::vector<int64_t>& indices) = 0;
  // Any trained tensor: the LLM's, and the vision file's when it trains.
  virtual float& weight(const std::string& tensor, int64_t index) = 0;

  // The learning rate of the steps to come (default: constant). Not saved in checkpoints.
  virtual void set_schedule(const LearningRateSchedule& schedule) = 0;

  // Only between optimizer steps (TrainProgress::step_taken, or between epochs).
  virtual void save_checkpoint(const std::string& path) const = 0;
  virtual void load_checkpoint(const std::string& path) = 0;
  virtual void export_gguf(const std::string& path, const ExportOptions& options = {}) const = 0;
  // The projector's vision file with the trained projector and tower layers
  // (TrainerOptions::projector_vision; throws when the trainer has none).
  virtual void export_vision_gguf(const std::string& path) const = 0;
};

}  // namespace edgevln::train
