// A collection's decisions as a stop head trains on them: per episode the raw inputs of each
// of the head's input groups (LATTE's hidden state already averaged, as inference averages
// it) and the goal_rank_camera_height targets; the episode split; the standardisation
// statistics; and batches laid out for the training graph.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "stop/collection-file.h"
#include "stop/head-config.h"
#include "stop/head-file.h"

namespace edgevln::stop {

struct HeadEpisode {
  int64_t episode_id = 0;
  bool success = false;
  int decisions = 0;
  std::vector<std::vector<float>> groups;  // per input_groups(config): decisions x width
  std::vector<float> targets;              // per decision
};

// "successful": the episodes the backbone solved (the paper's recipe); "all": every episode.
std::vector<HeadEpisode> head_episodes(const Collection& collection, const HeadConfig& config,
                                       const std::string& rollouts);

struct EpisodeSplit {
  std::vector<HeadEpisode> train, val, test;
};
// By episode, seeded: a shuffled order, the first val_fraction to validation, the next
// test_fraction to test, the rest to training.
EpisodeSplit split_episodes(std::vector<HeadEpisode> episodes, uint64_t seed, double val_fraction,
                            double test_fraction);

// Sets the norm.* tensors of `weights` to the training rows' mean and 1/std per column (0 for
// a column that never varies).
void fit_standardisation(const HeadConfig& config, const std::vector<HeadEpisode>& train,
                         HeadWeights& weights);

// One step's rows: inputs as build_head_graph reads them, standardised with `weights`.
struct HeadBatch {
  int rows = 0;  // the graph's rows (padding included)
  int real_rows = 0;
  std::vector<std::vector<float>> inputs;   // per graph_input_widths(): rows x width
  std::vector<float> targets, row_weights;  // per row
  std::vector<int32_t> positions;           // LATTE
  std::vector<float> mask;                  // LATTE: rows x rows
};

struct RowRef {
  size_t episode = 0;
  int decision = 0;
};
// MLP kinds: any decisions, each alone. `weight`: each real row's weight in the loss.
HeadBatch decision_batch(const HeadConfig& config, const HeadWeights& weights,
                         const std::vector<HeadEpisode>& episodes, const std::vector<RowRef>& rows,
                         int graph_rows, float weight);
// LATTE: whole episodes one after another; a row reads the rows of its own episode up to
// itself, within the buffer (the banded causal mask); padding rows read only themselves.
HeadBatch sequence_batch(const HeadConfig& config, const HeadWeights& weights,
                         const std::vector<HeadEpisode>& episodes,
                         const std::vector<size_t>& episode_indices, int graph_rows, float weight);

}  // namespace edgevln::stop
