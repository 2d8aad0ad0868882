// `edgevln train-backbone`: imitation of the simulator's expert, then on-policy rounds
// (DAgger: the driver runs the model of the previous round, the expert relabels the states it
// reaches, and training continues on all rounds' windows). Every round ends with a closed-loop
// evaluation on held-out episodes. Resumable: a rerun with the same arguments continues after
// the last finished epoch.
//
// Output directory: state.json (progress), checkpoint.gguf (trainer state), curve.jsonl (one
// line per epoch and per round evaluation), round-K/llm.gguf (and round-K/vision.gguf when the
// projector trains) and round-K/val/ (evaluation results), llm.gguf + vision.gguf (the
// trained pair) at the end, and recipe.json (one entry
// per command that trained, with its options).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "train/free-space-frames.h"
#include "train/reference-model.h"
#include "train/rollout-recorder.h"

namespace edgevln::train {

struct ImitationRunOptions {
  std::string init_llm, vision;  // `edgevln synth` output: the initial LLM and the vision
  // Train the vision file's projector with the LLM (TrainerOptions::projector_vision), and the
  // last train_tower_layers tower layers with it (TrainerOptions::tower_layers; 0: the tower
  // stays frozen). Each round writes round-K/vision.gguf, which its driver runs.
  bool train_projector = false;
  int train_tower_layers = 0;
  std::string episodes_path;  // train split
  std::string val_path;       // held-out split evaluated after each round; empty: none
  int val_count = 100;
  int expert_episodes = 1000;    // round 0
  int on_policy_episodes = 300;  // each later round
  int rollout_steps = 200;       // on-policy rollouts end here (the expert needs 66 on average)
  int rounds = 3;                // round 0 imitates the expert, the others are on-policy
  int epochs = 2;                // of round 0
  int on_policy_epochs = 0;      // of each later round, over every round's windows; 0 = epochs
  // On-policy rounds: the probability that the expert takes over at each window boundary, for
  // the rest of the episode (DAgger's policy mixture; see ExpertOptions). One value per
  // on-policy round, round 1 first; the last holds for the rounds after it; empty = 0.
  std::vector<double> expert_takeover;
  // Every round: the probability that an expert step executes another action while keeping the
  // expert's label (DART's noise injection; see ExpertOptions). The held-out windows stay clean.
  double expert_noise = 0.0;
  // The expert's heading tolerance in turns (sim::FollowerConfig::tolerance_turns), for every
  // label and expert step of the run, the held-out windows included.
  double expert_tolerance = 0.5;
  int keyframe_weight = 1;  // TrainerOptions::keyframe_weight
  // Round 0 adds this many free-space frames (train/free-space-frames.h) per expert episode,
  // each a sequence of its own, kept in every later round; 0 = none. Seeded by `seed`.
  int free_space_poses = 0;
  double free_space_metres = FreeSpaceOptions{}.free_ahead_m;
  float learning_rate = 1e-3f;  // the peak, per round
  bool cosine_decay = false;    // per round: down to a tenth of the peak at its last step
  int warmup_steps = 0;         // per round: linear warm-up
  int accumulate = 8;           // sequences per optimizer step
  uint64_t seed = 0;
  int threads = 2;
  sim::CameraConfig camera = reference_camera();
  std::string out_dir;
  bool progress = true;
};

// Runs or resumes the whole recipe; returns 0.
int run_imitation(const ImitationRunOptions& options);

}  // namespace edgevln::train
