// `edgevln stop-head collect`: closed-loop rollouts of a frozen backbone through the real
// driver, recording at every model call what the stop heads read (the tapped hidden states,
// the tower mean, the instruction's embedding) and what labels them (geodesic distance,
// the camera-height visibility of the goal), plus each episode's trajectory and outcome.
// Resumable and shardable like `eval`.
#pragma once

#include <edgevln/edgevln.h>

#include <string>

#include "eval/evaluator.h"
#include "sim/shortest-path-follower.h"
#include "stop/collection-file.h"

namespace edgevln::stop {

struct CollectOptions {
  // Episodes, ground truth, --out, shard, limit, camera, max steps, success distance.
  eval::EvalOptions run;
  // "own": the backbone drives (the paper's recipe keeps its successful rollouts);
  // "expert": the shortest-path expert drives while the backbone reads the frames.
  std::string source = "own";
  sim::FollowerConfig expert;
};

// The driver must tap `meta.tap_layers` and report vision features; `meta` names the
// backbone (the caller fills its files, widths, taps and, in meta.run, the runtime settings;
// the episodes, shard, camera and driver settings are added here).
// Returns the number of episodes in the shard's collection.
int run_collect(const CollectOptions& options, Driver& driver, const LanguageModel& llm,
                CollectionMeta meta);

// The tap layers a collection takes by default: the paper's 20 and 24 of 28, scaled to the
// backbone's depth (distinct, within 1..layers-1).
std::vector<int> default_tap_layers(int layers);
// The deepest of them (the paper's 24): what a hidden-state head reads by default; -1 for a
// backbone too shallow to tap.
int default_head_tap_layer(int layers);

}  // namespace edgevln::stop
