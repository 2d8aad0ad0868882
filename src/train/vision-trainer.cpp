#include "train/vision-trainer.h"

#include <edgevln/edgevln.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>

#include <unistd.h>

#include "common/append-file.h"
#include "common/atomic-file.h"
#include "eval/evaluator.h"
#include "eval/gzip-file.h"
#include "sim/random-poses.h"
#include "sim/random.h"
#include "train/checkpoint.h"
#include "train/learning-curve.h"
#include "train/vision-export.h"
#include "vision/pooling.h"

namespace edgevln::train {

using nlohmann::json;

namespace {

constexpr const char* kCheckpointKind = "vision-trainer-v1";

}  // namespace

VisionComputer::VisionComputer(const std::string& vision_path, const std::string& train, int frames,
                               uint64_t seed, int threads)
    : frames_(frames), cpu_(threads, 2, "vision trainer") {
  if (train != "all" && train != "projector" && train != "heads")
    throw Error("--train '" + train + "': expected all, projector or heads");
  if (frames < 1) throw Error("--batch: expected at least 1 frame");
  {
    model::GgufFile file(vision_path);
    weights_ = std::make_unique<VisionWeights>(file);
  }
  heads_ = std::make_unique<LabelHeads>(label_groups(),
                                        static_cast<int>(weights_->config().projection_dim), seed);
  if (train == "all") trainable_ = weights_->tower();
  if (train != "heads")
    for (ggml_tensor* t : weights_->projector()) trainable_.push_back(t);
  for (ggml_tensor* t : heads_->tensors()) trainable_.push_back(t);
  pooling_ = vision::bilinear_pooling_weights(static_cast<int>(weights_->config().patch_grid()),
                                              static_cast<int>(weights_->config().pooled_grid));
  try {
    const std::string what = "the graphs of " + std::to_string(frames) + " frames";
    forward_ = build_vision_graph(*weights_, *heads_, frames, false, trainable_);
    cpu_.allocate(0, forward_.graph, what);
    backward_ = build_vision_graph(*weights_, *heads_, frames, true, trainable_);
    cpu_.allocate(1, backward_.graph, what);
  } catch (...) {
    release();  // a throwing constructor runs no destructor
    throw;
  }
}

VisionComputer::~VisionComputer() {
  release();
}

void VisionComputer::release() {
  free_vision_graph(forward_);
  free_vision_graph(backward_);
}

double VisionComputer::compute(const std::vector<const LabelledFrame*>& batch, AdamW* optimizer,
                               std::vector<std::vector<float>>* logits,
                               std::vector<float>* pooled) {
  if (batch.empty() || batch.size() > static_cast<size_t>(frames_))
    throw Error("vision trainer: a batch of " + std::to_string(batch.size()) +
                " frames for a graph of " + std::to_string(frames_));
  VisionGraph& g = optimizer ? backward_ : forward_;
  if (optimizer) ggml_graph_reset(g.graph);  // the loss's gradient is 1, every other 0
  const auto frame = [&](int i) {
    return batch[static_cast<size_t>(i) < batch.size() ? static_cast<size_t>(i) : 0];
  };
  const size_t patch_floats = batch[0]->patches.size();
  for (int i = 0; i < frames_; ++i) {
    if (frame(i)->patches.size() != patch_floats || frame(i)->targets.size() != g.targets.size())
      throw Error("vision trainer: a frame that does not fit the vision file's shape");
    ggml_backend_tensor_set(g.patches, frame(i)->patches.data(), i * patch_floats * sizeof(float),
                            patch_floats * sizeof(float));
    for (size_t k = 0; k < g.targets.size(); ++k) {
      const size_t row_floats = static_cast<size_t>(ggml_nelements(g.targets[k])) / frames_;
      if (frame(i)->targets[k].size() != row_floats)
        throw Error("vision trainer: frame targets of another label set");
      ggml_backend_tensor_set(g.targets[k], frame(i)->targets[k].data(),
                              i * row_floats * sizeof(float), row_floats * sizeof(float));
    }
  }
  ggml_backend_tensor_set(g.pooling, pooling_.data(), 0, pooling_.size() * sizeof(float));
  cpu_.compute(g.graph);
  float loss = 0;
  ggml_backend_tensor_get(g.loss, &loss, 0, sizeof(float));
  if (logits) {
    logits->resize(g.logits.size());
    for (size_t k = 0; k < g.logits.size(); ++k) {
      (*logits)[k].resize(static_cast<size_t>(ggml_nelements(g.logits[k])));
      ggml_backend_tensor_get(g.logits[k], (*logits)[k].data(), 0, ggml_nbytes(g.logits[k]));
    }
  }
  if (pooled) {
    pooled->resize(static_cast<size_t>(ggml_nelements(g.pooled)));
    ggml_backend_tensor_get(g.pooled, pooled->data(), 0, ggml_nbytes(g.pooled));
  }
  if (optimizer)
    for (ggml_tensor* t : trainable_)
      if (ggml_tensor* grad = ggml_graph_get_grad(g.graph, t))
        optimizer->state_of(t).add_all(f32_data(grad));
  return loss;
}

namespace {

std::vector<LabelledFrame> held_out_frames(const VisionTrainOptions& o,
                                           const model::VisionConfig& config) {
  std::vector<LabelledFrame> frames;
  const auto scenes = episode_scenes(o.val_path);
  for (size_t h = 0; h < scenes.size(); ++h)
    for (const sim::AgentState& pose : sim::random_free_poses(
             *scenes[h], o.val_poses, sim::derive_seed(o.seed ^ 0x5EEDF00Dull, h)))
      if (scenes[h]->house.room_at(sim::floor_point(pose.position)) >= 0)
        frames.push_back(render_labelled_frame(*scenes[h], pose, o.camera, config));
  return frames;
}

VisionEvaluation evaluate(VisionComputer& computer, const std::vector<LabelledFrame>& frames,
                          int64_t step) {
  const auto& groups = computer.heads().groups();
  std::vector<double> loss(groups.size(), 0), correct(groups.size(), 0), rows(groups.size(), 0);
  std::vector<std::vector<double>> frequency(groups.size());
  for (size_t k = 0; k < groups.size(); ++k) frequency[k].assign(groups[k].classes.size(), 0);
  std::vector<std::vector<float>> logits;
  for (size_t start = 0; start < frames.size(); start += static_cast<size_t>(computer.frames())) {
    std::vector<const LabelledFrame*> batch;
    for (size_t i = start; i < std::min(frames.size(), start + computer.frames()); ++i)
      batch.push_back(&frames[i]);
    computer.compute(batch, nullptr, &logits);
    for (size_t k = 0; k < groups.size(); ++k) {
      const size_t n = groups[k].classes.size();
      for (size_t f = 0; f < batch.size(); ++f) {
        const std::vector<float>& target = batch[f]->targets[k];
        const size_t frame_rows = target.size() / n;
        for (size_t r = 0; r < frame_rows; ++r) {
          const float* l = &logits[k][(f * frame_rows + r) * n];
          const float* t = &target[r * n];
          const float top = *std::max_element(l, l + n);
          double z = 0;
          for (size_t c = 0; c < n; ++c) z += std::exp(static_cast<double>(l[c] - top));
          for (size_t c = 0; c < n; ++c)
            loss[k] -= t[c] * (static_cast<double>(l[c] - top) - std::log(z));
          const size_t wanted = static_cast<size_t>(std::max_element(t, t + n) - t);
          correct[k] += static_cast<size_t>(std::max_element(l, l + n) - l) == wanted;
          frequency[k][wanted] += 1;
          rows[k] += 1;
        }
      }
    }
  }
  VisionEvaluation e;
  e.step = step;
  for (size_t k = 0; k < groups.size(); ++k) {
    GroupScore s;
    s.group = groups[k].name;
    s.loss = loss[k] / rows[k];
    s.accuracy = correct[k] / rows[k];
    s.majority = *std::max_element(frequency[k].begin(), frequency[k].end()) / rows[k];
    e.loss += s.loss;
    e.groups.push_back(s);
  }
  return e;
}

json evaluation_json(const VisionEvaluation& e) {
  json groups = json::object();
  for (const GroupScore& s : e.groups)
    groups[s.group] = {{"loss", s.loss}, {"accuracy", s.accuracy}, {"majority", s.majority}};
  return groups;
}

}  // namespace

VisionTrainReport train_vision(const VisionTrainOptions& o) {
  if (o.init_path.empty() || o.episodes_path.empty() || o.val_path.empty() || o.out_dir.empty())
    throw Error("train-vision: --init, --episodes, --val and --out are required");
  if (o.steps < 1 || o.batch < 1 || o.val_poses < 1 || o.eval_every < 1 || o.checkpoint_every < 1)
    throw Error(
        "train-vision: --steps, --batch, --val-poses, --eval-every and "
        "--checkpoint-every must be >= 1");

  VisionComputer computer(o.init_path, o.train, o.batch, o.seed, o.threads);
  make_directories(o.out_dir);
  const json setup = {{"init", o.init_path},
                      {"episodes", o.episodes_path},
                      {"val", o.val_path},
                      {"train", o.train},
                      {"steps", o.steps},
                      {"batch", o.batch},
                      {"learning_rate", o.optimizer.learning_rate},
                      {"weight_decay", o.optimizer.weight_decay},
                      {"clip_norm", o.optimizer.clip_norm},
                      {"warmup_steps", o.warmup_steps},
                      {"val_poses", o.val_poses},
                      {"eval_every", o.eval_every},
                      {"camera", {o.camera.width, o.camera.height, o.camera.hfov_deg}},
                      {"seed", o.seed},
                      {"threads", o.threads}};
  eval::check_or_write_run_file(o.out_dir + "/train-run.json", setup);
  const model::VisionConfig& config = computer.weights().config();
  AdamW optimizer(computer.trainable(), o.optimizer);
  LearningRateSchedule schedule;
  schedule.shape = LearningRateSchedule::Shape::Cosine;
  schedule.steps = o.steps;
  schedule.warmup_steps = o.warmup_steps;
  optimizer.set_schedule(schedule);

  const std::string checkpoint = o.out_dir + "/checkpoint.gguf";
  const std::string curve = o.out_dir + "/curve.jsonl";
  TrainingCounters counters;
  counters.seed = o.seed;
  CheckpointExtras extras = {{"loss_sum", 0}, {"loss_steps", 0}};
  if (eval::file_exists(checkpoint)) {
    counters = load_checkpoint(checkpoint, optimizer, kCheckpointKind, &extras);
    if (counters.seed != o.seed)
      throw Error(checkpoint + ": seed " + std::to_string(counters.seed) + ", expected " +
                  std::to_string(o.seed));
    optimizer.set_steps(counters.step);
  }
  keep_curve_before(curve, "step", counters.step + 1, o.out_dir);

  const auto scenes = episode_scenes(o.episodes_path);
  const std::vector<LabelledFrame> val = held_out_frames(o, config);
  if (val.empty()) throw Error(o.val_path + ": no held-out frame could be rendered");
  if (o.progress)
    std::fprintf(stderr, "train-vision: %zu training houses, %zu held-out frames of %s\n",
                 scenes.size(), val.size(), o.val_path.c_str());
  VisionTrainReport report;
  report.vision_path = o.train == "heads" ? "" : o.out_dir + "/vision.gguf";
  const auto start = std::chrono::steady_clock::now();
  const int64_t first = counters.step;
  const bool tty = isatty(fileno(stderr));
  double drawn = -1;
  while (counters.step < o.steps) {
    std::vector<LabelledFrame> frames;
    for (int i = 0; i < o.batch; ++i)
      frames.push_back(stream_frame(scenes, o.seed, counters.step, i, o.camera, config));
    std::vector<const LabelledFrame*> batch;
    for (const auto& f : frames) batch.push_back(&f);
    const double loss = computer.compute(batch, &optimizer);
    if (!std::isfinite(loss))
      throw Error(o.out_dir + ": the training loss is not finite at step " +
                  std::to_string(counters.step) + " (training diverged): try a lower --lr");
    optimizer.step(1);
    counters.step = optimizer.steps();
    extras["loss_sum"] += loss;
    extras["loss_steps"] += 1;
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (o.progress && tty && seconds - drawn >= 0.5) {  // a log file gets the evaluations only
      drawn = seconds;
      std::fprintf(stderr, "\rtrain-vision: step %lld/%lld  loss %.4f  %.1f frames/s   ",
                   static_cast<long long>(counters.step), static_cast<long long>(o.steps), loss,
                   static_cast<double>(counters.step - first) * o.batch / seconds);
    }
    if (counters.step % o.eval_every == 0 || counters.step == o.steps) {
      report.last = evaluate(computer, val, counters.step);
      const double train_loss = extras["loss_sum"] / extras["loss_steps"];
      const json line = {{"step", counters.step},
                         {"train_loss", train_loss},
                         {"val_loss", report.last.loss},
                         {"val", evaluation_json(report.last)},
                         {"seconds", seconds}};
      if (!report.vision_path.empty())
        export_vision(o.init_path, computer.weights(), report.vision_path,
                      json({{"init", o.init_path},
                            {"episodes", o.episodes_path},
                            {"train", o.train},
                            {"step", counters.step},
                            {"batch", o.batch},
                            {"seed", o.seed},
                            {"val_loss", report.last.loss}})
                          .dump());
      const std::string text = line.dump() + "\n";
      append_durably(curve, text.data(), text.size());
      extras["loss_sum"] = 0;
      extras["loss_steps"] = 0;
      if (o.progress) {
        std::fprintf(stderr, "%strain-vision: step %lld  train %.4f  held-out %.4f ",
                     tty ? "\n" : "", static_cast<long long>(counters.step), train_loss,
                     report.last.loss);
        for (const GroupScore& s : report.last.groups)
          std::fprintf(stderr, " %s %.1f%%", s.group.c_str(), 100 * s.accuracy);
        std::fprintf(stderr, "\n");
      }
    }
    if (counters.step % o.checkpoint_every == 0 || counters.step == o.steps)
      save_checkpoint(checkpoint, optimizer, counters, kCheckpointKind, extras);
  }
  if (counters.step == first) report.last = evaluate(computer, val, counters.step);
  report.steps = counters.step;
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return report;
}

}  // namespace edgevln::train
