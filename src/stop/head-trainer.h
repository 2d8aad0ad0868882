// `edgevln stop-head train`: a stop head trained in C++ on a collection: split by episode,
// standardised inputs, AdamW (src/train's, with its checkpoints), MSE or asymmetric MSE,
// validation loss with early stopping, seeded and resumable, a learning curve per epoch.
//
// Output directory: head.gguf (the best epoch's weights so far, with the trigger defaults and
// the provenance), checkpoint.gguf (optimizer state, counters, early-stopping state),
// curve.jsonl (one line per epoch). A rerun with the same arguments resumes from the
// checkpoint; its result is the uninterrupted run's.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "stop/collection-file.h"
#include "stop/head-dataset.h"
#include "stop/head-graph.h"
#include "train/adamw.h"
#include "train/cpu-graphs.h"

namespace edgevln::stop {

// A head's parameters with the graphs to compute a batch's ranks, loss and gradients.
class HeadComputer {
 public:
  // `trainable` false: the forward graph only (evaluation).
  HeadComputer(const HeadConfig& config, const HeadWeights& weights, int rows, int threads,
               bool trainable = true);
  ~HeadComputer();
  HeadComputer(const HeadComputer&) = delete;
  HeadComputer& operator=(const HeadComputer&) = delete;

  HeadParameters& parameters() { return params_; }
  int rows() const { return rows_; }
  // The batch's weighted loss; `ranks` (rows) filled when given; with `backward` the
  // gradients are added into `optimizer`'s state.
  double compute(const HeadBatch& batch, std::vector<float>* ranks, train::AdamW* optimizer);

 private:
  void fill(const HeadGraph& graph, const HeadBatch& batch);
  void release();

  HeadParameters params_;
  int rows_;
  train::CpuGraphs cpu_;
  HeadGraph forward_, backward_;
};

struct HeadTrainOptions {
  HeadConfig head;                      // kind, tap layer, loss; widths from the collection
  std::string rollouts = "successful";  // successful | all
  uint64_t seed = 0;
  int max_epochs = 60;
  int patience = 8;      // epochs without a better validation loss before stopping
  int batch_rows = 256;  // decisions per step (LATTE: whole episodes up to this many rows)
  train::AdamWOptions optimizer = {1e-3f, 0.9f, 0.999f, 1e-8f, 0.01f, 1.0f};
  double val_fraction = 0.1, test_fraction = 0.1;
  int threads = 1;
  std::string out_dir;
  bool progress = true;
};

struct HeadTrainReport {
  int epochs = 0, best_epoch = -1;
  double best_val_loss = 0, test_loss = 0;
  size_t train_episodes = 0, val_episodes = 0, test_episodes = 0;
  size_t train_decisions = 0;
  double positive_fraction = 0;  // training targets above 0
  std::string head_path;
};

HeadTrainReport train_stop_head(const Collection& collection, const HeadTrainOptions& options);

// The mean loss of `episodes` under `weights` (for reports and tests).
double mean_loss(const HeadConfig& config, const HeadWeights& weights,
                 const std::vector<HeadEpisode>& episodes, int batch_rows, int threads);

}  // namespace edgevln::stop
