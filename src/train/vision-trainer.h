// `edgevln train-vision`: trains a vision file's tower and projector (or only its projector, or
// only linear label heads: a probe of what the rows already hold) to read the renderer's labels
// (vision-labels.h) from frames of the embedded simulator's houses.
//
// Training frames are drawn afresh at every step: frame i of step s is a random free pose in a
// house of the --episodes file, both chosen by (seed, s, i), so the data is a function of the
// step and a resumed run sees exactly the frames an uninterrupted one does. Held-out frames
// are fixed: --val-poses poses in every house of the --val file.
//
// Output directory: vision.gguf (the init file with the trained tensors, written at every
// evaluation; not with --train heads), checkpoint.gguf, curve.jsonl (one line per evaluation),
// train-run.json (the settings; a rerun must match them). A rerun with the same arguments
// resumes from the checkpoint and ends with the uninterrupted run's files.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "sim/camera.h"
#include "train/adamw.h"
#include "train/cpu-graphs.h"
#include "train/labelled-frames.h"
#include "train/vision-graph.h"

namespace edgevln::train {

struct VisionTrainOptions {
  std::string init_path;      // the vision GGUF to start from
  std::string episodes_path;  // training houses: the scenes of these episodes
  std::string val_path;       // held-out houses
  std::string out_dir;
  std::string train = "all";  // all | projector | heads
  int64_t steps = 2000;
  int batch = 32;  // frames per optimizer step
  AdamWOptions optimizer = {1e-3f, 0.9f, 0.999f, 1e-8f, 0.01f, 1.0f};
  int64_t warmup_steps = 100;  // then a half cosine to a tenth at the last step
  int val_poses = 32;          // per held-out house
  int64_t eval_every = 250;
  int64_t checkpoint_every = 50;
  sim::CameraConfig camera;  // the frames' camera (the reference model's: 160x120, 79 degrees)
  uint64_t seed = 0;
  int threads = 1;
  bool progress = true;
};

// Per label group, over the held-out frames.
struct GroupScore {
  std::string group;
  double loss = 0;      // mean cross-entropy per row
  double accuracy = 0;  // argmax of the logits = argmax of the target
  double majority = 0;  // the accuracy of always answering the most frequent class
};

struct VisionEvaluation {
  int64_t step = 0;
  double loss = 0;  // sum over groups, as the training loss
  std::vector<GroupScore> groups;
};

struct VisionTrainReport {
  int64_t steps = 0;
  double seconds = 0;  // this invocation's
  VisionEvaluation last;
  std::string vision_path;  // empty with --train heads
};

VisionTrainReport train_vision(const VisionTrainOptions& options);

// The vision file's weights and label heads with a batch graph for training and one for
// evaluation.
class VisionComputer {
 public:
  VisionComputer(const std::string& vision_path, const std::string& train, int frames,
                 uint64_t seed, int threads);
  ~VisionComputer();
  VisionComputer(const VisionComputer&) = delete;
  VisionComputer& operator=(const VisionComputer&) = delete;

  const VisionWeights& weights() const { return *weights_; }
  const LabelHeads& heads() const { return *heads_; }
  const std::vector<ggml_tensor*>& trainable() const { return trainable_; }
  int frames() const { return frames_; }
  // The batch's loss; with `optimizer` its gradients are added into the optimizer's state.
  // `logits` (per group) and `pooled` ([frames, tokens, dim]) are filled when given. A batch of
  // fewer frames than the graph's is padded with its first frame.
  double compute(const std::vector<const LabelledFrame*>& batch, AdamW* optimizer,
                 std::vector<std::vector<float>>* logits = nullptr,
                 std::vector<float>* pooled = nullptr);

 private:
  void release();

  std::unique_ptr<VisionWeights> weights_;
  std::unique_ptr<LabelHeads> heads_;
  std::vector<ggml_tensor*> trainable_;
  int frames_;
  CpuGraphs cpu_;
  VisionGraph forward_, backward_;
  std::vector<float> pooling_;
};

}  // namespace edgevln::train
