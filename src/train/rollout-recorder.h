// Records what training needs from a closed-loop episode: at each step the action taken and the
// expert's action at that state (the label), and for the frames the driver would encode (call
// frames and possible memory frames) their embeddings and token voxels. The policy is the
// expert itself (imitation) or the driver running the model being trained (on-policy rounds:
// its states, the expert's labels).
#pragma once

#include <edgevln/edgevln.h>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "driver/memory-schedule.h"
#include "eval/agent.h"
#include "prune/cell-geometry.h"
#include "sim/random.h"
#include "sim/shortest-path-follower.h"

namespace edgevln::train {

struct RecordedStep {
  Action taken = Action::Stop;
  Action expert = Action::Stop;
  // At a model call: the chunk answered there, as it stands in the LLM context.
  bool call = false;
  bool by_expert = false;  // the expert acted (imitation, or after it took over)
  std::vector<Action> chunk;
  std::vector<float> embedding;  // tokens x dim, for call frames and possible memory frames
  // The same frames' hidden state entering tower layer RecordedEpisode::features_layer
  // (patches x tower width), when the recorder keeps it.
  std::shared_ptr<const std::vector<float>> tower_features;
  bool has_cells = false;
  prune::CellVoxels cells;
};

struct RecordedEpisode {
  int64_t episode_id = 0;
  std::string instruction;
  std::vector<RecordedStep> steps;
  int takeover_step = -1;   // where the expert took over from the driver; -1: it did not
  int noisy_steps = 0;      // expert steps that executed another action than its label
  int features_layer = -1;  // whose input the steps' tower_features hold; -1: none kept
};

struct ExpertOptions {
  // DAgger's mixture of policies, at window granularity: at each window boundary after the
  // first window the expert takes over from the driver, for the rest of the episode, with this
  // probability. A window's context is rebuilt from the memory frames alone, so the expert's
  // windows are consistent contexts, and they reach the goal (STOP labels) from the states the
  // driver led to. Draws are seeded by (seed, episode id).
  double takeover = 0.0;
  uint64_t seed = 0;
  sim::FollowerConfig follower;  // how the expert steers, for its labels and its own steps
  // DART's noise injection: at each of its own steps the expert executes, with this
  // probability (below 1), a uniformly drawn other move (never STOP) while its label stays
  // the expert's. The data then holds states off the expert's path (headed at walls, past the
  // goal) with the expert's correction, and action histories that do not predict the next label,
  // and, unlike on-policy rounds, it still reaches the goal. Draws are seeded by (seed, episode
  // id).
  double noise = 0.0;
};

class RolloutRecorder final : public eval::Agent {
 public:
  // `student` null: the expert acts, in chunks of options.max_chunk_actions. Otherwise the
  // driver acts and is reset per episode. `options` are the driver's: which frames it encodes
  // (window, memory, longest chunk) and how it prunes. `features_layer` >= 0: keep each
  // encoded frame's hidden state entering that tower layer too (VisionEncoder::encode's
  // features_layer; the feature layer for the tower output), from which a trainer of the
  // projector and the last tower layers computes its rows.
  RolloutRecorder(VisionEncoder& vision, Driver* student, const DriverOptions& options,
                  const ExpertOptions& expert = {}, int features_layer = -1);
  // A layer, not a flag: `true` would name layer 1.
  RolloutRecorder(VisionEncoder&, Driver*, const DriverOptions&, const ExpertOptions&,
                  bool) = delete;

  void reset(const eval::EpisodeContext& context) override;
  Action act(const Observation& observation) override;
  // The episode recorded since the last reset; the expert's chunks are filled in here, since
  // they are only known once their steps have been taken.
  RecordedEpisode finish();

 private:
  bool expert_acts(int step);  // draws the takeover at window boundaries
  Action with_noise(Action expert);

  VisionEncoder& vision_;
  Driver* student_;
  int chunk_actions_;
  ExpertOptions expert_options_;
  int features_layer_;
  sim::Rng takeover_draws_{0};  // this episode's takeover draws
  sim::Rng noise_draws_{0};     // and its noise's, a stream of its own
  driver::WindowSchedule schedule_;
  PruneOptions prune_;
  int grid_;
  std::unique_ptr<eval::Agent> expert_;
  RecordedEpisode episode_;
};

}  // namespace edgevln::train
