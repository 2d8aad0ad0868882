#include "stop/head-trainer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numeric>

#include "common/append-file.h"
#include "common/atomic-file.h"
#include "common/splitmix64.h"
#include "eval/evaluator.h"
#include "eval/gzip-file.h"
#include "train/checkpoint.h"
#include "train/learning-curve.h"

namespace edgevln::stop {

using nlohmann::json;

namespace {

constexpr const char* kCheckpointKind = "stop-head-trainer-v1";

// The batches of an epoch: MLP rows are decisions, taken in `order` (decision indices into
// all_decisions); LATTE rows are whole episodes, taken in `order` (episode indices) and packed
// until the next would pass `batch_rows` (an episode longer than that is a batch alone).
struct Plan {
  std::vector<std::vector<RowRef>> decisions;
  std::vector<std::vector<size_t>> episodes;
};

std::vector<RowRef> all_decisions(const std::vector<HeadEpisode>& episodes) {
  std::vector<RowRef> all;
  for (size_t e = 0; e < episodes.size(); ++e)
    for (int k = 0; k < episodes[e].decisions; ++k) all.push_back({e, k});
  return all;
}

Plan plan_batches(const HeadConfig& c, const std::vector<HeadEpisode>& episodes,
                  const std::vector<size_t>& order, int batch_rows) {
  Plan plan;
  if (c.kind != HeadKind::Latte) {
    const std::vector<RowRef> all = all_decisions(episodes);
    for (size_t start = 0; start < order.size(); start += static_cast<size_t>(batch_rows)) {
      std::vector<RowRef> batch;
      for (size_t i = start; i < std::min(order.size(), start + batch_rows); ++i)
        batch.push_back(all[order[i]]);
      plan.decisions.push_back(std::move(batch));
    }
    return plan;
  }
  std::vector<size_t> batch;
  int rows = 0;
  for (size_t e : order) {
    const int n = episodes[e].decisions;
    if (!batch.empty() && rows + n > batch_rows) {
      plan.episodes.push_back(batch);
      batch.clear();
      rows = 0;
    }
    batch.push_back(e);
    rows += n;
  }
  if (!batch.empty()) plan.episodes.push_back(batch);
  return plan;
}

// Runs `fn` over the plan's batches; each real row weighs 1 / (its batch's rows) with `mean`,
// else 1 (a sum of squared errors).
template <class F>
void for_each_batch(const HeadConfig& c, const HeadWeights& w,
                    const std::vector<HeadEpisode>& episodes, const Plan& plan, int graph_rows,
                    bool mean, F&& fn) {
  for (const auto& batch : plan.decisions)
    fn(decision_batch(c, w, episodes, batch, graph_rows,
                      mean ? 1.0f / static_cast<float>(batch.size()) : 1.0f));
  for (const auto& batch : plan.episodes) {
    int rows = 0;
    for (size_t e : batch) rows += episodes[e].decisions;
    fn(sequence_batch(c, w, episodes, batch, graph_rows,
                      mean ? 1.0f / static_cast<float>(rows) : 1.0f));
  }
}

std::vector<size_t> identity(size_t n) {
  std::vector<size_t> order(n);
  std::iota(order.begin(), order.end(), size_t{0});
  return order;
}

std::vector<size_t> shuffled(size_t n, uint64_t seed) {
  std::vector<size_t> order = identity(n);
  uint64_t state = seed;
  for (size_t i = n; i > 1; --i) std::swap(order[i - 1], order[splitmix64(&state) % i]);
  return order;
}

uint64_t epoch_seed(uint64_t seed, int64_t epoch) {
  return seed ^ (0xD1B54A32D192ED03ull * static_cast<uint64_t>(epoch + 1));
}

int longest(const std::vector<HeadEpisode>& episodes) {
  int n = 0;
  for (const auto& e : episodes) n = std::max(n, e.decisions);
  return n;
}

// The graph rows a set of episodes needs: a batch, or the longest LATTE episode.
int graph_rows(const HeadConfig& c, const std::vector<HeadEpisode>& episodes, int batch_rows) {
  return c.kind == HeadKind::Latte ? std::max(batch_rows, longest(episodes)) : batch_rows;
}

// The mean loss over `episodes` with the computer's current weights.
double mean_loss_of(HeadComputer& computer, const HeadConfig& c,
                    const std::vector<HeadEpisode>& episodes, int batch_rows) {
  const HeadWeights w = computer.parameters().weights();
  const size_t units = c.kind == HeadKind::Latte ? episodes.size() : all_decisions(episodes).size();
  double sum = 0;
  size_t n = 0;
  for_each_batch(c, w, episodes, plan_batches(c, episodes, identity(units), batch_rows),
                 computer.rows(), false, [&](const HeadBatch& b) {
                   sum += computer.compute(b, nullptr, nullptr);
                   n += static_cast<size_t>(b.real_rows);
                 });
  return n ? sum / static_cast<double>(n) : 0.0;
}

}  // namespace

HeadComputer::HeadComputer(const HeadConfig& config, const HeadWeights& weights, int rows,
                           int threads, bool trainable)
    : params_(config, weights), rows_(rows), cpu_(threads, 2, "stop head") {
  try {
    const std::string what = "the head's graphs of " + std::to_string(rows) + " rows";
    forward_ = build_head_graph(params_, rows, false);
    cpu_.allocate(0, forward_.graph, what);
    if (trainable) {
      backward_ = build_head_graph(params_, rows, true);
      cpu_.allocate(1, backward_.graph, what);
    }
  } catch (...) {
    release();  // a throwing constructor runs no destructor
    throw;
  }
}

HeadComputer::~HeadComputer() {
  release();
}

void HeadComputer::release() {
  if (forward_.ctx) free_head_graph(forward_);
  if (backward_.ctx) free_head_graph(backward_);
}

void HeadComputer::fill(const HeadGraph& g, const HeadBatch& b) {
  if (b.rows != rows_)
    throw Error("stop head: a batch of " + std::to_string(b.rows) + " rows for a graph of " +
                std::to_string(rows_));
  for (size_t i = 0; i < g.inputs.size(); ++i)
    ggml_backend_tensor_set(g.inputs[i], b.inputs[i].data(), 0, b.inputs[i].size() * sizeof(float));
  ggml_backend_tensor_set(g.targets, b.targets.data(), 0, b.targets.size() * sizeof(float));
  ggml_backend_tensor_set(g.row_weights, b.row_weights.data(), 0,
                          b.row_weights.size() * sizeof(float));
  if (g.positions) {
    ggml_backend_tensor_set(g.positions, b.positions.data(), 0,
                            b.positions.size() * sizeof(int32_t));
    ggml_backend_tensor_set(g.mask, b.mask.data(), 0, b.mask.size() * sizeof(float));
  }
}

double HeadComputer::compute(const HeadBatch& batch, std::vector<float>* ranks,
                             train::AdamW* optimizer) {
  if (optimizer && !backward_.graph) throw Error("stop head: a forward-only computer cannot train");
  HeadGraph& g = optimizer ? backward_ : forward_;
  if (optimizer) ggml_graph_reset(g.graph);  // the loss's gradient is 1, every other 0
  fill(g, batch);
  cpu_.compute(g.graph);
  float loss = 0;
  ggml_backend_tensor_get(g.loss, &loss, 0, sizeof(float));
  if (ranks) {
    ranks->resize(static_cast<size_t>(rows_));
    ggml_backend_tensor_get(g.ranks, ranks->data(), 0, ranks->size() * sizeof(float));
  }
  if (optimizer)
    for (ggml_tensor* t : params_.trainable())
      if (ggml_tensor* grad = ggml_graph_get_grad(g.graph, t))
        optimizer->state_of(t).add_all(static_cast<const float*>(grad->data));
  return loss;
}

double mean_loss(const HeadConfig& c, const HeadWeights& w,
                 const std::vector<HeadEpisode>& episodes, int batch_rows, int threads) {
  HeadComputer computer(c, w, graph_rows(c, episodes, batch_rows), threads, /*trainable=*/false);
  return mean_loss_of(computer, c, episodes, batch_rows);
}

HeadTrainReport train_stop_head(const Collection& col, const HeadTrainOptions& o) {
  if (o.out_dir.empty()) throw Error("--out: expected an output directory");
  if (o.max_epochs < 1 || o.patience < 1 || o.batch_rows < 1)
    throw Error("stop-head train: --epochs, --patience and --batch must be >= 1");
  HeadConfig c = o.head;
  const CollectionMeta& m = col.meta();
  if (c.reads_hidden()) c.hidden_width = m.llm_width;
  if (c.reads_vision()) c.vision_width = m.tower_width;
  if (c.reads_instruction()) c.instruction_width = m.llm_width;
  validate_head_config(c, "stop-head train");
  c.backbone_llm = m.llm;
  c.backbone_llm_sha256 = m.llm_sha256;
  c.backbone_vision = m.vision;
  c.backbone_vision_sha256 = m.vision_sha256;

  make_directories(o.out_dir);
  const json setup = {{"collections", col.where()},
                      {"source", m.source},
                      {"backbone_llm_sha256", m.llm_sha256},
                      {"kind", kind_name(c.kind)},
                      {"tap_layer", c.tap_layer},
                      {"loss", loss_name(c.loss)},
                      {"asymmetry", c.asymmetry},
                      {"mlp_widths", c.mlp_widths},
                      {"rollouts", o.rollouts},
                      {"seed", o.seed},
                      {"max_epochs", o.max_epochs},
                      {"patience", o.patience},
                      {"batch_rows", o.batch_rows},
                      {"learning_rate", o.optimizer.learning_rate},
                      {"weight_decay", o.optimizer.weight_decay},
                      {"clip_norm", o.optimizer.clip_norm},
                      {"val_fraction", o.val_fraction},
                      {"test_fraction", o.test_fraction},
                      {"threads", o.threads}};
  eval::check_or_write_run_file(o.out_dir + "/train-run.json", setup);

  std::vector<HeadEpisode> episodes = head_episodes(col, c, o.rollouts);
  const size_t found = episodes.size();
  EpisodeSplit split = split_episodes(std::move(episodes), o.seed, o.val_fraction, o.test_fraction);
  if (split.train.empty() || split.val.empty())
    throw Error(col.where() + ": " + std::to_string(found) + " episodes with decisions" +
                (o.rollouts == "successful" ? " among the successful ones" : "") +
                ": too few for a training and a validation part (try --rollouts all, or an "
                "expert collection)");

  HeadTrainReport report;
  report.train_episodes = split.train.size();
  report.val_episodes = split.val.size();
  report.test_episodes = split.test.size();
  size_t positive = 0;
  for (const auto& e : split.train) {
    report.train_decisions += static_cast<size_t>(e.decisions);
    for (float t : e.targets) positive += t > 0;
  }
  report.positive_fraction =
      static_cast<double>(positive) / static_cast<double>(report.train_decisions);

  HeadWeights weights = initial_weights(c, o.seed);
  fit_standardisation(c, split.train, weights);
  HeadComputer computer(c, weights, graph_rows(c, split.train, o.batch_rows), o.threads);
  HeadComputer validation(c, weights, graph_rows(c, split.val, o.batch_rows), o.threads, false);
  // Weight decay on the layers' matrices only, as AdamWOptions says (not on positions, norms,
  // biases or the last layer's [in, 1] matrix, which ggml counts as one-dimensional).
  std::vector<bool> decay;
  for (const ParameterSpec& spec : head_parameters(c))
    if (spec.trainable) decay.push_back(spec.init == ParameterSpec::Init::Matrix);
  train::AdamW optimizer(computer.parameters().trainable(), o.optimizer, decay);

  const std::string checkpoint = o.out_dir + "/checkpoint.gguf";
  const std::string curve = o.out_dir + "/curve.jsonl";
  report.head_path = o.out_dir + "/head.gguf";
  train::TrainingCounters counters;
  counters.seed = o.seed;
  train::CheckpointExtras extras = {{"best_val_loss", std::numeric_limits<double>::infinity()},
                                    {"best_epoch", -1},
                                    {"epochs_since_best", 0}};
  if (eval::file_exists(checkpoint)) {
    counters = train::load_checkpoint(checkpoint, optimizer, kCheckpointKind, &extras);
    if (counters.seed != o.seed)
      throw Error(checkpoint + ": seed " + std::to_string(counters.seed) + ", expected " +
                  std::to_string(o.seed));
  }
  train::keep_curve_before(curve, "epoch", counters.epoch, o.out_dir);

  const auto provenance = [&](int epochs, double test_loss) {
    return json({{"collections", col.where()},
                 {"source", m.source},
                 {"rollouts", o.rollouts},
                 {"seed", o.seed},
                 {"episodes",
                  {{"train", report.train_episodes},
                   {"val", report.val_episodes},
                   {"test", report.test_episodes}}},
                 {"train_decisions", report.train_decisions},
                 {"positive_fraction", report.positive_fraction},
                 {"epochs", epochs},
                 {"best_epoch", static_cast<int>(extras["best_epoch"])},
                 {"val_loss", extras["best_val_loss"]},
                 {"test_loss", test_loss},
                 {"learning_rate", o.optimizer.learning_rate},
                 {"batch_rows", o.batch_rows}})
        .dump();
  };

  const auto start = std::chrono::steady_clock::now();
  while (counters.epoch < o.max_epochs && extras["epochs_since_best"] < o.patience) {
    const int64_t epoch = counters.epoch;
    const size_t units = c.kind == HeadKind::Latte ? split.train.size() : report.train_decisions;
    const Plan plan =
        plan_batches(c, split.train, shuffled(units, epoch_seed(o.seed, epoch)), o.batch_rows);
    double train_sum = 0;
    size_t train_rows = 0;
    const HeadWeights stats = computer.parameters().weights();  // the norm tensors never change
    for_each_batch(c, stats, split.train, plan, computer.rows(), true, [&](const HeadBatch& b) {
      train_sum += computer.compute(b, nullptr, &optimizer) * b.real_rows;
      train_rows += static_cast<size_t>(b.real_rows);
      optimizer.step(1);
    });
    const HeadWeights now = computer.parameters().weights();
    validation.parameters().set(now);
    const double val_loss = mean_loss_of(validation, c, split.val, o.batch_rows);
    if (!std::isfinite(val_loss))
      throw Error(o.out_dir + ": the validation loss is not finite at epoch " +
                  std::to_string(epoch) + " (training diverged): try a lower --lr");
    const double train_loss = train_sum / static_cast<double>(train_rows);
    const bool improved = val_loss < extras["best_val_loss"];
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const std::string line = json({{"epoch", epoch},
                                   {"train_loss", train_loss},
                                   {"val_loss", val_loss},
                                   {"improved", improved},
                                   {"steps", optimizer.steps()},
                                   {"seconds", seconds}})
                                 .dump() +
                             "\n";
    append_durably(curve, line.data(), line.size());
    if (improved) {
      extras["best_val_loss"] = val_loss;
      extras["best_epoch"] = static_cast<double>(epoch);
      extras["epochs_since_best"] = 0;
      HeadConfig best = c;
      best.training = provenance(static_cast<int>(epoch) + 1, std::nan(""));
      write_head_file(report.head_path, {best, now});
    } else {
      extras["epochs_since_best"] += 1;
    }
    counters.epoch = epoch + 1;
    counters.step = optimizer.steps();
    train::save_checkpoint(checkpoint, optimizer, counters, kCheckpointKind, extras);
    if (o.progress)
      std::fprintf(stderr, "stop-head train %s: epoch %lld  train %.5f  val %.5f%s\n",
                   kind_name(c.kind), static_cast<long long>(epoch), train_loss, val_loss,
                   improved ? "  (best)" : "");
  }
  // The best epoch's head, its test loss and the whole run's provenance.
  HeadFile best = read_head_file(report.head_path);
  report.epochs = static_cast<int>(counters.epoch);
  report.best_epoch = static_cast<int>(extras["best_epoch"]);
  report.best_val_loss = extras["best_val_loss"];
  report.test_loss =
      split.test.empty() ? 0.0 : mean_loss(c, best.weights, split.test, o.batch_rows, o.threads);
  best.config.training = provenance(report.epochs, report.test_loss);
  write_head_file(report.head_path, best);
  return report;
}

}  // namespace edgevln::stop
