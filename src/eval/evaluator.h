// The closed-loop evaluator behind `edgevln eval`: runs an agent on VLN-CE episodes in the
// embedded simulator and writes one JSON line per episode.
//
// Output directory: results.jsonl, summary.json and run.json, or with --shard i/N
// results-shard-i-of-N.jsonl, summary-shard-i-of-N.json and run-shard-i-of-N.json (so shards
// may share a directory); maps/<episode_id>.png with --maps. (The CLI's driver runs add
// latency{-shard-i-of-N}.json and, with --steps, steps/<episode_id>.jsonl: cli/driver-eval.h.)
// Resumable: every line is appended and fsynced when its episode ends; a rerun with the same
// arguments reads the completed episode ids back (a truncated last line from a killed run is
// cut off) and runs only the rest. Which episodes a shard holds: eval/shard.h.
#pragma once

#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "eval/agent.h"
#include "eval/episode.h"
#include "eval/results.h"
#include "eval/shard.h"
#include "sim/camera.h"
#include "sim/shortest-path-follower.h"

namespace edgevln::eval {

struct EvalOptions {
  std::string episodes_path;
  std::string ground_truth_path;  // empty: FILE_gt.json.gz beside the episodes (nDTW falls back
                                  // to the reference path when there is none)
  std::string agent_name = "expert";
  std::string out_dir;
  int shard_index = 0, shard_count = 1;
  ShardBy shard_by = ShardBy::episode;
  int limit = 0;  // 0: all episodes of the shard
  bool write_maps = false;
  int max_steps = 500;
  double success_distance = 3.0;
  uint64_t seed = 0;  // random agent
  sim::CameraConfig camera;
  bool progress = true;
  // What else identifies the agent (the driver's files, stop head and trigger): part of the
  // run record a resumed run must match. Null: nothing more.
  nlohmann::json agent_config;
  // Called when an episode has ended and before its result line is appended: what it writes
  // for the episode survives a kill, since a resume reruns every episode without a line.
  std::function<void(const Episode&)> episode_finished;
};

// Factory for "expert" (with `expert`'s settings) | "random" (seeded with `seed`) | "forward".
AgentFactory baseline_agent_factory(const std::string& name, uint64_t seed,
                                    const sim::FollowerConfig& expert = {});

// The pieces of run_eval that other closed-loop runs (stop-head collection) share:
// the positions in `set` of the options' shard, limited.
std::vector<size_t> shard_positions_of(const EpisodeSet& set, const EvalOptions& options);
// A rerun must use the arguments of the run it resumes: writes `record` to `path`, or checks
// that the one there holds the same values.
void check_or_write_run_file(const std::string& path, const nlohmann::json& record);
// Throws naming `where` when an episode's scene is not one the embedded simulator renders.
void require_renderable_scenes(const EpisodeSet& set, const std::vector<size_t>& positions,
                               const std::string& where);
// The ground truth the options name (or FILE_gt.json.gz beside the episodes, when there);
// `found` says whether there was one.
GroundTruthMap load_ground_truth(const EvalOptions& options, bool* found);
// nDTW's reference: the ground-truth locations, else the episode's reference path.
std::vector<Point3> gt_locations_of(const Episode& episode, const GroundTruthMap& gt);

// Runs (or resumes) the evaluation; returns the summary of the shard's results so far.
EvalSummary run_eval(const EvalOptions& options, const AgentFactory& make_agent);
// CLI entry: runs, prints the table, returns 0.
int run_eval_command(const EvalOptions& options, const AgentFactory& make_agent);

// One episode in closed loop (also used by `record`); fills the trajectory for maps.
struct EpisodeRun {
  EpisodeResult result;
  std::vector<Point3> positions;     // start, then after every action
  std::vector<double> distances;     // geodesic distance to the goal at each position
  std::vector<int> collision_steps;  // the steps whose action collided (and slid)
};
EpisodeRun run_episode(const Episode& episode, const std::vector<Point3>& gt_locations,
                       Agent& agent, const EvalOptions& options);

}  // namespace edgevln::eval
