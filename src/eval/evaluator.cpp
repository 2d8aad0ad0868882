#include "eval/evaluator.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <set>

#include "edgevln/edgevln.h"
#include "eval/baseline-agents.h"
#include "eval/episode-io.h"
#include "eval/gzip-file.h"
#include "eval/metrics.h"
#include "eval/progress-bar.h"
#include "sim/environment.h"
#include "sim/top-down-map.h"

namespace edgevln::eval {
namespace {

using nlohmann::json;

std::string point_text(const Point3& p) {
  char text[96];
  std::snprintf(text, sizeof text, "%.3f, %.3f, %.3f", p[0], p[1], p[2]);
  return text;
}

json run_record(const EvalOptions& o, int expected) {
  json record = {
      {"episodes", o.episodes_path},
      {"agent", o.agent_name},
      {"shard", std::to_string(o.shard_index) + "/" + std::to_string(o.shard_count)},
      {"limit", o.limit},
      {"max_steps", o.max_steps},
      {"success_distance", o.success_distance},
      {"seed", o.seed},
      {"camera",
       {{"width", o.camera.width}, {"height", o.camera.height}, {"hfov_deg", o.camera.hfov_deg}}},
      {"expected", expected}};
  // Only when not the default, so run files written before scene shards existed still resume.
  if (o.shard_by != ShardBy::episode) record["shard_by"] = shard_by_name(o.shard_by);
  if (!o.agent_config.is_null()) record["agent_config"] = o.agent_config;
  return record;
}

}  // namespace

void check_or_write_run_file(const std::string& path, const json& now) {
  if (file_exists(path)) {
    json before;
    try {
      before = json::parse(read_maybe_gzip(path));
    } catch (const json::exception& e) {
      throw Error(path + ": unreadable run record (" + e.what() + ")");
    }
    for (auto it = now.begin(); it != now.end(); ++it) {
      if (!before.contains(it.key()) || before[it.key()] != it.value())
        throw Error(path + ": this directory holds a run with " + it.key() + " = " +
                    (before.contains(it.key()) ? before[it.key()].dump() : std::string("(none)")) +
                    ", not " + it.value().dump() +
                    "; use another --out or the same arguments to resume");
    }
    // A key only the earlier run recorded (--shard-by scene, a driver's agent_config) differs too.
    for (auto it = before.begin(); it != before.end(); ++it)
      if (!now.contains(it.key()))
        throw Error(path + ": this directory holds a run with " + it.key() + " = " +
                    it.value().dump() + ", which this run does not have" +
                    "; use another --out or the same arguments to resume");
    return;
  }
  write_maybe_gzip(path, now.dump(2) + "\n");
}

std::vector<size_t> shard_positions_of(const EpisodeSet& set, const EvalOptions& o) {
  std::vector<std::string> scenes;
  scenes.reserve(set.episodes.size());
  for (const Episode& e : set.episodes) scenes.push_back(e.scene_id);
  return shard_positions(scenes, o.shard_index, o.shard_count, o.shard_by, o.limit);
}

AgentFactory baseline_agent_factory(const std::string& name, uint64_t seed,
                                    const sim::FollowerConfig& expert) {
  make_baseline_agent(name, seed, expert);  // validates the name now
  return [name, seed, expert]() { return make_baseline_agent(name, seed, expert); };
}

void require_renderable_scenes(const EpisodeSet& set, const std::vector<size_t>& positions,
                               const std::string& where) {
  std::set<std::string> bad;
  for (size_t k : positions) {
    int n = 0;
    if (!sim::parse_house_scene_id(set.episodes[k].scene_id, &n))
      bad.insert(set.episodes[k].scene_id);
  }
  if (!bad.empty())
    throw Error(
        where + ": " + std::to_string(bad.size()) +
        " scene id(s) the embedded simulator cannot render, e.g. \"" + *bad.begin() +
        "\"; it renders only \"edgevln/house_NNNN\" scenes. Real VLN-CE scenes need Habitat: see "
        "docs/evaluation.md, \"Habitat bridge\"");
}

GroundTruthMap load_ground_truth(const EvalOptions& o, bool* found) {
  const std::string gt_path =
      o.ground_truth_path.empty() ? ground_truth_path_for(o.episodes_path) : o.ground_truth_path;
  *found = file_exists(gt_path);
  if (*found) return read_ground_truth(gt_path);
  if (!o.ground_truth_path.empty()) throw Error(gt_path + ": ground-truth file not found");
  return {};
}

std::vector<Point3> gt_locations_of(const Episode& episode, const GroundTruthMap& gt) {
  const auto it = gt.find(episode.episode_id);
  return it != gt.end() ? it->second.locations : episode.reference_path;
}

EpisodeRun run_episode(const Episode& ep, const std::vector<Point3>& gt_locations, Agent& agent,
                       const EvalOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  sim::Environment env(sim::load_scene(ep.scene_id));
  sim::AgentState start;
  start.position = ep.start_position;
  start.yaw = sim::quaternion_to_yaw(ep.start_rotation);
  try {
    env.reset(start, ep.goal_position);
  } catch (const Error& e) {
    throw Error(o.episodes_path + ": episode " + std::to_string(ep.episode_id) + ": " + e.what());
  }
  if (!std::isfinite(env.distance_to_goal()))
    throw Error(o.episodes_path + ": episode " + std::to_string(ep.episode_id) + " (" +
                ep.scene_id + "): no path from start_position [" + point_text(ep.start_position) +
                "] to the goal [" + point_text(ep.goal_position) +
                "] on the scene's floor (outside the house, or walled off)");
  agent.reset({ep, env});
  EpisodeRun run;
  Trajectory traj;
  traj.positions.push_back(env.state().position);
  traj.distances_to_goal.push_back(env.distance_to_goal());
  const bool render = agent.needs_observation();
  for (int step = 0; step < o.max_steps; ++step) {
    Observation obs;
    if (render) {
      obs = env.observe(o.camera);
    } else {
      obs.has_pose = true;
      obs.camera_to_world = sim::camera_pose(env.state(), o.camera);
      obs.intrinsics = sim::camera_intrinsics(o.camera);
    }
    const Action a = agent.act(obs);
    const int code = static_cast<int>(a);
    if (code < 0 || code > 3)
      throw Error("agent " + o.agent_name + ": returned action code " + std::to_string(code) +
                  ", expected 0-3");
    run.result.actions.push_back(code);
    ++traj.steps;
    if (a == Action::Stop) {
      traj.stop_called = true;
      break;
    }
    if (env.step(a).collided) {
      ++run.result.collisions;
      run.collision_steps.push_back(step);
    }
    traj.positions.push_back(env.state().position);
    traj.distances_to_goal.push_back(env.distance_to_goal());
  }
  const EpisodeMetrics m =
      compute_metrics(traj, ep.geodesic_distance, gt_locations, o.success_distance);
  EpisodeResult& r = run.result;
  r.scene_id = ep.scene_id;
  r.episode_id = ep.episode_id;
  r.trajectory_id = ep.trajectory_id;
  r.success = m.success;
  r.spl = m.spl;
  r.os = m.oracle_success;
  r.ne = m.ne;
  r.steps = m.steps;
  r.episode_instruction = ep.instruction_text;
  r.tl = m.tl;
  r.ndtw = m.ndtw;
  r.geodesic_distance = ep.geodesic_distance;
  r.stop_called = traj.stop_called;
  r.agent = o.agent_name;
  r.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  run.positions = std::move(traj.positions);
  run.distances = std::move(traj.distances_to_goal);
  return run;
}

EvalSummary run_eval(const EvalOptions& o, const AgentFactory& make_agent) {
  if (o.out_dir.empty()) throw Error("--out: expected an output directory");
  const EpisodeSet set = read_episodes(o.episodes_path);
  const std::vector<size_t> mine = shard_positions_of(set, o);
  require_renderable_scenes(set, mine, o.episodes_path);
  bool have_gt = false;
  const GroundTruthMap gt = load_ground_truth(o, &have_gt);

  make_directories(o.out_dir);
  const std::string suffix = shard_suffix(o.shard_index, o.shard_count);
  check_or_write_run_file(o.out_dir + "/run" + suffix + ".json",
                          run_record(o, static_cast<int>(mine.size())));
  const std::string results_path = o.out_dir + "/results" + suffix + ".jsonl";
  std::vector<EpisodeResult> results = read_results_file(results_path, true);
  std::set<int64_t> done;
  int successes = 0, oracle = 0;
  for (const EpisodeResult& r : results) {
    done.insert(r.episode_id);
    successes += r.success;
    oracle += r.os;
  }
  if (o.write_maps) make_directories(o.out_dir + "/maps");
  std::unique_ptr<Agent> agent;
  ProgressBar bar(static_cast<int>(mine.size()), static_cast<int>(done.size()), o.progress,
                  "eval " + o.agent_name);
  int finished = static_cast<int>(done.size());
  for (size_t k : mine) {
    const Episode& ep = set.episodes[k];
    if (done.count(ep.episode_id)) continue;
    if (!agent) agent = make_agent();
    const EpisodeRun run = run_episode(ep, gt_locations_of(ep, gt), *agent, o);
    // The map (and the hook's files) before the result line: a resume skips an episode whose
    // line landed, so what is written after it would be lost to a kill between the two.
    if (o.write_maps) {
      const auto scene = sim::load_scene(ep.scene_id);
      sim::MapPaths paths;
      for (const Point3& p : ep.reference_path) paths.reference.push_back({p[0], p[2]});
      for (const Point3& p : run.positions) paths.agent.push_back({p[0], p[2]});
      paths.goal = {ep.goal_position[0], ep.goal_position[2]};
      paths.goal_radius = o.success_distance;
      sim::write_top_down_map(o.out_dir + "/maps/" + std::to_string(ep.episode_id) + ".png",
                              scene->house, paths);
    }
    if (o.episode_finished) o.episode_finished(ep);
    append_result_line(results_path, run.result);
    done.insert(ep.episode_id);
    results.push_back(run.result);
    successes += run.result.success;
    oracle += run.result.os;
    ++finished;
    bar.update(finished, successes, oracle);
  }
  bar.finish();
  // Only this shard's episodes count (a stale line of another run would have failed run.json).
  EvalSummary summary = summarize(results, static_cast<int>(mine.size()));
  if (summary.agent.empty()) summary.agent = o.agent_name;
  if (!have_gt) summary.ndtw_reference = "reference_path";
  write_maybe_gzip(o.out_dir + "/summary" + suffix + ".json", summary_to_json(summary) + "\n");
  return summary;
}

int run_eval_command(const EvalOptions& o, const AgentFactory& make_agent) {
  const EvalSummary s = run_eval(o, make_agent);
  print_summary_table(stdout, s);
  return 0;
}

}  // namespace edgevln::eval
