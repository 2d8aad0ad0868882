#include "train/backbone-trainer.h"

#include <edgevln/edgevln.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <numeric>
#include <thread>

#include "common/splitmix64.h"
#include "model/gguf-file.h"
#include "train/checkpoint.h"
#include "train/cpu-graphs.h"
#include "train/llm-weights.h"
#include "train/projector-graph.h"
#include "train/sequence-check.h"
#include "train/training-graph.h"
#include "train/vision-export.h"
#include "vision/pooling.h"

namespace edgevln::train {

namespace {

struct PassResult {
  double loss_sum = 0;  // unweighted cross-entropy summed over the labels
  int labels = 0, correct = 0;
  int keyframe_labels = 0, keyframe_correct = 0;
};

// The graph's label rows: every label once, keyframes `weight` times in all, so that the
// graph's mean cross-entropy is the weighted objective.
struct LabelRows {
  std::vector<int32_t> positions, labels;
  std::vector<size_t> first;  // per label: its first row
};

LabelRows label_rows(const TrainingSequence& s, int keyframe_weight) {
  LabelRows rows;
  for (size_t i = 0; i < s.labels.size(); ++i) {
    rows.first.push_back(rows.positions.size());
    const bool keyframe = !s.keyframes.empty() && s.keyframes[i];
    for (int k = 0; k < (keyframe ? keyframe_weight : 1); ++k) {
      rows.positions.push_back(s.label_positions[i]);
      rows.labels.push_back(s.labels[i]);
    }
  }
  return rows;
}

// The projector's vision file, checked against the LLM it feeds and the tower layers asked
// for; null when none trains.
std::unique_ptr<VisionWeights> projector_weights(const TrainerOptions& o,
                                                 const std::string& init_gguf,
                                                 const model::LlmConfig& llm) {
  if (o.projector_vision.empty()) {
    if (o.tower_layers != 0)
      throw Error("trainer: tower_layers " + std::to_string(o.tower_layers) +
                  " without projector_vision: the tower trains only with the projector");
    return nullptr;
  }
  model::GgufFile file(o.projector_vision);
  auto weights = std::make_unique<VisionWeights>(file);
  const std::string mismatch = model::backbone_pair_mismatch(
      init_gguf, llm.n_embd, o.projector_vision, weights->config().projection_dim);
  if (!mismatch.empty()) throw Error("trainer: " + mismatch);
  const auto feature_layer = static_cast<int>(weights->config().feature_layer);
  if (o.tower_layers < 0 || o.tower_layers > feature_layer)
    throw Error("trainer: tower_layers " + std::to_string(o.tower_layers) + ", expected 0.." +
                std::to_string(feature_layer) + " (the tower layers " + o.projector_vision +
                " runs, edgevln.vision.feature_layer)");
  return weights;
}

// The tower layer whose input the sequences' frames hold: the first one that trains.
uint32_t first_trained_layer(const VisionWeights& vision, int tower_layers) {
  return vision.config().feature_layer - static_cast<uint32_t>(tower_layers);
}

std::vector<ggml_tensor*> trained_tensors(const LlmWeights& llm, const VisionWeights* vision,
                                          int tower_layers) {
  std::vector<ggml_tensor*> all = llm.tensors();
  if (vision)
    for (ggml_tensor* t : vision->end_from(first_trained_layer(*vision, tower_layers)))
      all.push_back(t);
  return all;
}

// -log softmax(row)[column], in double.
double cross_entropy(const float* row, size_t columns, int column) {
  const double top = *std::max_element(row, row + columns);
  double sum = 0;
  for (size_t c = 0; c < columns; ++c) sum += std::exp(double(row[c]) - top);
  return top + std::log(sum) - double(row[column]);
}

class GgmlBackboneTrainer final : public BackboneTrainer {
 public:
  GgmlBackboneTrainer(const std::string& init_gguf, const TrainerOptions& options);

  const model::LlmConfig& config() const override { return weights_.config(); }
  int64_t step() const override { return optimizer_.steps(); }
  int64_t epoch() const override { return counters_.epoch; }
  EpochStats train_epoch(const std::vector<TrainingSequence>& sequences,
                         const TrainProgressFn& progress) override;
  EpochStats evaluate(const std::vector<TrainingSequence>& sequences) override;
  ForwardResult forward(const TrainingSequence& sequence, int layer) override;
  std::vector<float> gradient(const TrainingSequence& sequence, const std::string& tensor,
                              const std::vector<int64_t>& indices) override;
  float& weight(const std::string& tensor, int64_t index) override;
  void set_schedule(const LearningRateSchedule& schedule) override {
    optimizer_.set_schedule(schedule);
  }
  void save_checkpoint(const std::string& path) const override;
  void load_checkpoint(const std::string& path) override;
  void export_gguf(const std::string& path, const ExportOptions& options) const override;
  void export_vision_gguf(const std::string& path) const override;

 private:
  // One forward (and with `backward`, the gradient accumulated into the optimizer state).
  PassResult run(const TrainingSequence& s, const std::string& where, bool backward, int tap_layer,
                 ForwardResult* out);
  void fill_inputs(const SequenceGraph& g, const TrainingSequence& s, const LabelRows& label,
                   const float* image_rows);
  void accumulate(const SequenceGraph& g, const TrainingSequence& s);
  void set_projector_inputs(const ProjectorGraph& p, const TrainingSequence& s);
  // The projector's pass over the sequence's frames (graph slot 1): its rows in position order.
  std::vector<float> project(const ProjectorGraph& p, const TrainingSequence& s);
  // The image rows' gradients (the LLM graph's, at the image positions) back into the projector.
  void accumulate_projector(const ProjectorGraph& p, const SequenceGraph& g,
                            const TrainingSequence& s);
  ggml_tensor* find_trained(const std::string& name) const;
  std::vector<size_t> epoch_order(size_t count) const;

  TrainerOptions options_;
  model::GgufFile init_;
  LlmWeights weights_;
  std::unique_ptr<VisionWeights> projector_;  // null: the image rows are fixed
  std::vector<float> pooling_;                // the projector's bilinear pooling matrix
  AdamW optimizer_;
  TrainingCounters counters_;
  CpuGraphs cpu_;
};

GgmlBackboneTrainer::GgmlBackboneTrainer(const std::string& init_gguf,
                                         const TrainerOptions& options)
    : options_(options),
      init_(init_gguf),
      weights_(init_),
      projector_(projector_weights(options, init_gguf, weights_.config())),
      optimizer_(trained_tensors(weights_, projector_.get(), options.tower_layers),
                 options.optimizer),
      cpu_(options.threads, 2, init_gguf) {
  if (projector_)
    pooling_ = vision::bilinear_pooling_weights(static_cast<int>(projector_->config().patch_grid()),
                                                static_cast<int>(projector_->config().pooled_grid));
  const auto n_vocab = static_cast<int64_t>(weights_.config().n_vocab);
  for (size_t i = 0; i < options_.candidates.size(); ++i) {
    const int32_t t = options_.candidates[i];
    if (t < 0 || t >= n_vocab)
      throw Error("trainer: candidate token " + std::to_string(t) + " is outside the " +
                  std::to_string(n_vocab) + "-token vocabulary of " + init_gguf);
    if (std::count(options_.candidates.begin(), options_.candidates.end(), t) > 1)
      throw Error("trainer: candidate token " + std::to_string(t) + " is listed twice");
  }
  if (options_.keyframe_weight < 1 || options_.keyframe_weight > 100)
    throw Error("trainer: keyframe weight is " + std::to_string(options_.keyframe_weight) +
                ", expected 1..100 (how many times a keyframe label counts)");
  if (options_.accumulation < 1)
    throw Error("trainer: accumulation is " + std::to_string(options_.accumulation) +
                ", expected >= 1 sequence per optimizer step");
  counters_.seed = options_.seed;
}

void GgmlBackboneTrainer::fill_inputs(const SequenceGraph& g, const TrainingSequence& s,
                                      const LabelRows& label, const float* image_rows) {
  const auto n = static_cast<int64_t>(s.tokens.size());
  const int64_t e = weights_.config().n_embd;
  const size_t row_bytes = static_cast<size_t>(e) * sizeof(float);
  // Input rows as llama.cpp's build_inp_embd: get_rows of token_embd, or batch.embd rows.
  std::vector<float> rows(static_cast<size_t>(n * e));
  const float* table = f32_data(weights_.token_embd());
  const float* image = image_rows;
  for (int64_t p = 0; p < n; ++p) {
    const int32_t t = s.tokens[static_cast<size_t>(p)];
    const float* src = t == -1 ? image : table + static_cast<int64_t>(t) * e;
    if (t == -1) image += e;
    std::memcpy(rows.data() + p * e, src, row_bytes);
  }
  ggml_backend_tensor_set(g.input_rows, rows.data(), 0, rows.size() * sizeof(float));

  std::vector<int32_t> positions(static_cast<size_t>(n));
  std::iota(positions.begin(), positions.end(), 0);
  ggml_backend_tensor_set(g.positions, positions.data(), 0, positions.size() * sizeof(int32_t));
  std::vector<float> mask(static_cast<size_t>(n * n), 0.0f);
  for (int64_t q = 0; q < n; ++q)
    std::fill(mask.begin() + q * n + q + 1, mask.begin() + (q + 1) * n,
              -std::numeric_limits<float>::infinity());
  ggml_backend_tensor_set(g.mask, mask.data(), 0, mask.size() * sizeof(float));
  ggml_backend_tensor_set(g.label_rows, label.positions.data(), 0,
                          label.positions.size() * sizeof(int32_t));

  if (g.output_rows) {
    const float* head = f32_data(weights_.output());
    for (size_t j = 0; j < options_.candidates.size(); ++j)
      ggml_backend_tensor_set(g.output_rows, head + int64_t(options_.candidates[j]) * e,
                              j * row_bytes, row_bytes);
  }
  const auto columns = static_cast<size_t>(g.targets->ne[0]);
  std::vector<float> targets(columns * label.labels.size(), 0.0f);
  for (size_t i = 0; i < label.labels.size(); ++i)
    targets[i * columns +
            static_cast<size_t>(target_column(label.labels[i], options_.candidates))] = 1.0f;
  ggml_backend_tensor_set(g.targets, targets.data(), 0, targets.size() * sizeof(float));
}

// Gathered rows carry their gradient back to the table rows they came from (get_rows_back).
void GgmlBackboneTrainer::accumulate(const SequenceGraph& g, const TrainingSequence& s) {
  for (ggml_tensor* w : weights_.tensors())
    if (ggml_tensor* grad = ggml_graph_get_grad(g.graph, w))
      optimizer_.state_of(w).add_all(f32_data(grad));
  const int64_t e = weights_.config().n_embd;
  ParameterState& embd = optimizer_.state_of(weights_.token_embd());
  const float* input_grad = f32_data(ggml_graph_get_grad(g.graph, g.input_rows));
  for (size_t p = 0; p < s.tokens.size(); ++p)
    if (s.tokens[p] != -1) embd.add_row(s.tokens[p], input_grad + static_cast<int64_t>(p) * e);
  if (g.output_rows) {
    ParameterState& head = optimizer_.state_of(weights_.output());
    const float* head_grad = f32_data(ggml_graph_get_grad(g.graph, g.output_rows));
    for (size_t j = 0; j < options_.candidates.size(); ++j)
      head.add_row(options_.candidates[j], head_grad + static_cast<int64_t>(j) * e);
  }
}

void GgmlBackboneTrainer::set_projector_inputs(const ProjectorGraph& p, const TrainingSequence& s) {
  std::vector<float> features;
  for (const auto& frame : s.frames) features.insert(features.end(), frame->begin(), frame->end());
  ggml_backend_tensor_set(p.features, features.data(), 0, features.size() * sizeof(float));
  ggml_backend_tensor_set(p.pooling, pooling_.data(), 0, pooling_.size() * sizeof(float));
}

std::vector<float> GgmlBackboneTrainer::project(const ProjectorGraph& p,
                                                const TrainingSequence& s) {
  set_projector_inputs(p, s);
  std::vector<float> zero(static_cast<size_t>(ggml_nelements(p.upstream)), 0.0f);
  ggml_backend_tensor_set(p.upstream, zero.data(), 0, zero.size() * sizeof(float));
  if (ggml_graph_get_grad(p.graph, p.loss)) ggml_graph_reset(p.graph);
  cpu_.compute(p.graph);
  std::vector<float> pooled(static_cast<size_t>(ggml_nelements(p.pooled)));
  ggml_backend_tensor_get(p.pooled, pooled.data(), 0, pooled.size() * sizeof(float));
  const size_t e = weights_.config().n_embd;
  std::vector<float> rows;
  rows.reserve(s.image_sources.size() * e);
  for (int32_t source : s.image_sources) {
    const float* row = pooled.data() + static_cast<size_t>(source) * e;
    rows.insert(rows.end(), row, row + e);
  }
  return rows;
}

void GgmlBackboneTrainer::accumulate_projector(const ProjectorGraph& p, const SequenceGraph& g,
                                               const TrainingSequence& s) {
  const size_t e = weights_.config().n_embd;
  const float* input_grad = f32_data(ggml_graph_get_grad(g.graph, g.input_rows));
  std::vector<float> upstream(static_cast<size_t>(ggml_nelements(p.upstream)), 0.0f);
  size_t image = 0;
  for (size_t position = 0; position < s.tokens.size(); ++position) {
    if (s.tokens[position] != -1) continue;
    float* into = upstream.data() + static_cast<size_t>(s.image_sources[image++]) * e;
    const float* grad = input_grad + position * e;
    for (size_t k = 0; k < e; ++k) into[k] += grad[k];
  }
  // The allocator may have reused the inputs' memory after their last reader: set them again.
  set_projector_inputs(p, s);
  ggml_backend_tensor_set(p.upstream, upstream.data(), 0, upstream.size() * sizeof(float));
  ggml_graph_reset(p.graph);
  cpu_.compute(p.graph);
  for (ggml_tensor* w : p.trained)
    optimizer_.state_of(w).add_all(f32_data(ggml_graph_get_grad(p.graph, w)));
}

PassResult GgmlBackboneTrainer::run(const TrainingSequence& s, const std::string& where,
                                    bool backward, int tap_layer, ForwardResult* out) {
  check_sequence(s, weights_.config(), options_.candidates, where);
  if (projector_) {
    const model::VisionConfig& vc = projector_->config();
    check_image_sources(s, static_cast<size_t>(vc.patch_grid() * vc.patch_grid() * vc.width),
                        static_cast<int>(vc.tokens_per_frame()),
                        static_cast<int>(first_trained_layer(*projector_, options_.tower_layers)),
                        where);
  }
  const bool projected = projector_ && !s.frames.empty();
  const LabelRows label = label_rows(s, options_.keyframe_weight);
  GraphShape shape;
  shape.positions = static_cast<int>(s.tokens.size());
  shape.labels = static_cast<int>(label.positions.size());
  shape.candidates = static_cast<int>(options_.candidates.size());
  shape.tap_layer = tap_layer;
  shape.backward = backward;
  SequenceGraph g = build_sequence_graph(weights_, shape);
  ProjectorGraph p;
  PassResult result;
  try {
    std::vector<float> image_rows;
    if (projected) {
      p = build_projector_graph(*projector_, static_cast<int>(s.frames.size()), backward,
                                first_trained_layer(*projector_, options_.tower_layers));
      cpu_.allocate(1, p.graph,
                    "the projector graph of " + std::to_string(s.frames.size()) + " frames");
      image_rows = project(p, s);
    }
    cpu_.allocate(0, g.graph,
                  "the training graph of " + std::to_string(shape.positions) + " positions");
    if (backward) ggml_graph_reset(g.graph);  // loss gradient 1
    fill_inputs(g, s, label, projected ? image_rows.data() : s.image_rows.data());
    cpu_.compute(g.graph);
    const auto columns = static_cast<size_t>(g.logits->ne[0]);
    std::vector<float> all_rows(columns * label.positions.size());
    ggml_backend_tensor_get(g.logits, all_rows.data(), 0, all_rows.size() * sizeof(float));
    std::vector<float> logits;  // each label's first row, for `out`
    result.labels = static_cast<int>(s.labels.size());
    for (size_t i = 0; i < s.labels.size(); ++i) {
      const float* row = all_rows.data() + label.first[i] * columns;
      if (out) logits.insert(logits.end(), row, row + columns);
      const int column = target_column(s.labels[i], options_.candidates);
      const bool correct = std::max_element(row, row + columns) - row == column;
      result.loss_sum += cross_entropy(row, columns, column);
      result.correct += correct;
      if (!s.keyframes.empty() && s.keyframes[i]) {
        ++result.keyframe_labels;
        result.keyframe_correct += correct;
      }
    }
    if (backward) accumulate(g, s);
    if (backward && projected) accumulate_projector(p, g, s);
    if (out) {
      if (projected)
        out->image_rows = std::move(image_rows);
      else
        out->image_rows = s.image_rows;
      out->rows = result.labels;
      out->columns = static_cast<int>(columns);
      out->logits = std::move(logits);
      ggml_backend_tensor_get(g.loss, &out->loss, 0, sizeof(float));
      if (g.tap) {
        out->hidden.resize(static_cast<size_t>(ggml_nelements(g.tap)));
        ggml_backend_tensor_get(g.tap, out->hidden.data(), 0, ggml_nbytes(g.tap));
      }
    }
  } catch (...) {
    free_sequence_graph(g);
    free_projector_graph(p);
    throw;
  }
  free_sequence_graph(g);
  free_projector_graph(p);
  return result;
}

std::vector<size_t> GgmlBackboneTrainer::epoch_order(size_t count) const {
  std::vector<size_t> order(count);
  std::iota(order.begin(), order.end(), size_t{0});
  uint64_t state =
      options_.seed ^ (0xD1B54A32D192ED03ull * static_cast<uint64_t>(counters_.epoch + 1));
  for (size_t i = count; i > 1; --i) std::swap(order[i - 1], order[splitmix64(&state) % i]);
  return order;
}

EpochStats GgmlBackboneTrainer::train_epoch(const std::vector<TrainingSequence>& sequences,
                                            const TrainProgressFn& progress) {
  if (sequences.empty()) throw Error("trainer: train_epoch needs at least one sequence");
  const auto total = static_cast<int64_t>(sequences.size());
  if (counters_.epoch_position > 0 && counters_.epoch_size != total)
    throw Error("trainer: the resumed epoch had " + std::to_string(counters_.epoch_size) +
                " sequences, this call passes " + std::to_string(total) +
                " (resume with the same training set)");
  counters_.epoch_size = total;
  const auto order = epoch_order(sequences.size());
  int pending = 0;
  for (int64_t i = counters_.epoch_position; i < total; ++i) {
    const size_t index = order[static_cast<size_t>(i)];
    const PassResult r =
        run(sequences[index], "training sequence " + std::to_string(index), true, -1, nullptr);
    counters_.epoch_loss_sum += r.loss_sum;
    counters_.epoch_labels += r.labels;
    counters_.epoch_correct += r.correct;
    counters_.epoch_position = i + 1;
    TrainProgress p;
    if (++pending == options_.accumulation || i + 1 == total) {
      optimizer_.step(pending);
      pending = 0;
      p.step_taken = true;
    }
    counters_.step = optimizer_.steps();
    if (progress) {
      p.epoch = counters_.epoch;
      p.done = static_cast<int>(i + 1);
      p.total = static_cast<int>(total);
      p.mean_loss = counters_.epoch_loss_sum / double(counters_.epoch_labels);
      p.step = counters_.step;
      progress(p);
    }
  }
  EpochStats stats;
  stats.epoch = counters_.epoch;
  stats.sequences = static_cast<int>(total);
  stats.labels = counters_.epoch_labels;
  stats.mean_loss = counters_.epoch_loss_sum / double(counters_.epoch_labels);
  stats.accuracy = double(counters_.epoch_correct) / double(counters_.epoch_labels);
  stats.steps = counters_.step;
  ++counters_.epoch;
  counters_.epoch_position = counters_.epoch_size = 0;
  counters_.epoch_loss_sum = 0;
  counters_.epoch_labels = counters_.epoch_correct = 0;
  return stats;
}

EpochStats GgmlBackboneTrainer::evaluate(const std::vector<TrainingSequence>& sequences) {
  if (sequences.empty()) throw Error("trainer: evaluate needs at least one sequence");
  EpochStats stats;
  stats.epoch = -1;
  double loss_sum = 0;
  int64_t correct = 0, keyframe_correct = 0;
  for (size_t i = 0; i < sequences.size(); ++i) {
    const PassResult r =
        run(sequences[i], "evaluation sequence " + std::to_string(i), false, -1, nullptr);
    loss_sum += r.loss_sum;
    stats.labels += r.labels;
    correct += r.correct;
    stats.keyframe_labels += r.keyframe_labels;
    keyframe_correct += r.keyframe_correct;
  }
  stats.sequences = static_cast<int>(sequences.size());
  stats.mean_loss = loss_sum / double(stats.labels);
  stats.accuracy = double(correct) / double(stats.labels);
  if (stats.keyframe_labels > 0)
    stats.keyframe_accuracy = double(keyframe_correct) / double(stats.keyframe_labels);
  stats.steps = optimizer_.steps();
  return stats;
}

ForwardResult GgmlBackboneTrainer::forward(const TrainingSequence& sequence, int layer) {
  const auto n_layer = static_cast<int>(weights_.config().n_layer);
  if (layer != -1 && (layer < 1 || layer > n_layer))
    throw Error("trainer: layer " + std::to_string(layer) + " is out of range: expected 1.." +
                std::to_string(n_layer) + " (Hugging Face hidden_states index) or -1");
  ForwardResult result;
  run(sequence, "sequence", false, layer, &result);
  return result;
}

std::vector<float> GgmlBackboneTrainer::gradient(const TrainingSequence& sequence,
                                                 const std::string& tensor,
                                                 const std::vector<int64_t>& indices) {
  if (optimizer_.has_gradient())
    throw Error("trainer: gradient() needs no gradient pending (mid optimizer step)");
  const ParameterState& state = optimizer_.state_of(find_trained(tensor));
  for (int64_t i : indices)
    if (i < 0 || i >= static_cast<int64_t>(state.grad.size()))
      throw Error("trainer: index " + std::to_string(i) + " is outside tensor '" + tensor + "'");
  run(sequence, "sequence", true, -1, nullptr);
  std::vector<float> values;
  for (int64_t i : indices) values.push_back(state.grad[static_cast<size_t>(i)]);
  optimizer_.clear_gradients();
  return values;
}

ggml_tensor* GgmlBackboneTrainer::find_trained(const std::string& name) const {
  if (projector_ && VisionWeights::holds(name)) return projector_->find(name);
  return weights_.find(name);
}

float& GgmlBackboneTrainer::weight(const std::string& tensor, int64_t index) {
  ggml_tensor* t = find_trained(tensor);
  if (index < 0 || index >= ggml_nelements(t))
    throw Error("trainer: index " + std::to_string(index) + " is outside tensor '" + tensor + "'");
  return f32_data(t)[index];
}

void GgmlBackboneTrainer::save_checkpoint(const std::string& path) const {
  if (optimizer_.has_gradient())
    throw Error(path + ": a checkpoint can only be saved between optimizer steps");
  train::save_checkpoint(path, optimizer_, counters_);
}

void GgmlBackboneTrainer::load_checkpoint(const std::string& path) {
  const TrainingCounters loaded = train::load_checkpoint(path, optimizer_);
  if (loaded.seed != options_.seed)
    throw Error(path + ": checkpoint of a run with seed " + std::to_string(loaded.seed) +
                ", this trainer has seed " + std::to_string(options_.seed) +
                " (the epoch orders would differ)");
  counters_ = loaded;
}

void GgmlBackboneTrainer::export_gguf(const std::string& path, const ExportOptions& options) const {
  export_llm_gguf(init_, weights_, path, options, optimizer_.steps());
}

void GgmlBackboneTrainer::export_vision_gguf(const std::string& path) const {
  if (!projector_)
    throw Error(path + ": this trainer trains no projector (TrainerOptions::projector_vision)");
  const std::string trained =
      options_.tower_layers == 0
          ? "projector"
          : "projector and last " + std::to_string(options_.tower_layers) + " tower layers";
  export_vision(options_.projector_vision, *projector_, path,
                trained + " trained with the LLM " + init_.path() + ", optimizer step " +
                    std::to_string(optimizer_.steps()));
}

}  // namespace

std::unique_ptr<BackboneTrainer> BackboneTrainer::create(const std::string& init_gguf,
                                                         const TrainerOptions& options) {
  return std::make_unique<GgmlBackboneTrainer>(init_gguf, options);
}

}  // namespace edgevln::train
