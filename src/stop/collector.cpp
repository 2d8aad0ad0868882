#include "stop/collector.h"

#include <algorithm>
#include <cmath>

#include "driver/step-json.h"
#include "eval/baseline-agents.h"
#include "eval/episode-io.h"
#include "eval/progress-bar.h"
#include "sim/environment.h"
#include "stop/goal-label.h"
#include "stop/head-inputs.h"

namespace edgevln::stop {

namespace {

// Steps the driver at every observation and records its model calls; the action taken is the
// driver's, or the expert's with source "expert" (the driver then reads frames of a path it
// did not choose, its own answers still in its context).
class CollectingAgent final : public eval::Agent {
 public:
  CollectingAgent(Driver& driver, const LanguageModel& llm, bool expert_drives,
                  const sim::FollowerConfig& expert)
      : driver_(driver),
        llm_(llm),
        expert_(expert_drives ? eval::make_expert_agent(expert) : nullptr) {}

  void reset(const eval::EpisodeContext& context) override {
    driver_.reset(context.episode.instruction_text);
    if (expert_) expert_->reset(context);
    environment_ = &context.environment;
    goal_ = context.episode.goal_position;
    record_ = {};
    rows_ = instruction_embedding(llm_, context.episode.instruction_text);
    step_ = 0;
  }

  Action act(const Observation& observation) override {
    const StepResult result = driver_.step(observation);
    if (result.generated) {
      if (result.features.empty() || result.vision_feature.empty())
        throw Error(
            "stop-head collect: the driver returned no features (tap layers and vision "
            "features must be on)");
      record_.decision_steps.push_back(step_);
      record_.distances.push_back(environment_->distance_to_goal());
      record_.visible.push_back(goal_in_sight(observation, goal_) ? 1 : 0);
      for (const auto& f : result.features) rows_.insert(rows_.end(), f.begin(), f.end());
      rows_.insert(rows_.end(), result.vision_feature.begin(), result.vision_feature.end());
    }
    ++step_;
    return expert_ ? expert_->act(observation) : result.action;
  }

  CollectedEpisode& record() { return record_; }
  const std::vector<float>& rows() const { return rows_; }

 private:
  Driver& driver_;
  const LanguageModel& llm_;
  std::unique_ptr<eval::Agent> expert_;
  const sim::Environment* environment_ = nullptr;
  eval::Point3 goal_{};
  CollectedEpisode record_;
  std::vector<float> rows_;
  int step_ = 0;
};

}  // namespace

std::vector<int> default_tap_layers(int layers) {
  std::vector<int> taps;
  if (layers < 2) return taps;
  for (int paper : {20, 24}) {
    int layer = static_cast<int>(std::lround(paper * layers / 28.0));
    layer = std::clamp(layer, 1, std::max(1, layers - 1));
    while (std::find(taps.begin(), taps.end(), layer) != taps.end() && layer > 1) --layer;
    if (std::find(taps.begin(), taps.end(), layer) == taps.end() && layer <= layers - 1)
      taps.push_back(layer);
  }
  std::sort(taps.begin(), taps.end());
  return taps;
}

int default_head_tap_layer(int layers) {
  const auto taps = default_tap_layers(layers);
  return taps.empty() ? -1 : taps.back();
}

int run_collect(const CollectOptions& o, Driver& driver, const LanguageModel& llm,
                CollectionMeta meta) {
  const eval::EvalOptions& run = o.run;
  if (run.out_dir.empty()) throw Error("--out: expected a collection directory");
  if (o.source != "own" && o.source != "expert")
    throw Error("--source: found '" + o.source + "', expected own | expert");
  if (llm.tap_layers() != meta.tap_layers)
    throw Error("stop-head collect: the LLM taps other layers than the collection records");
  const eval::EpisodeSet set = eval::read_episodes(run.episodes_path);
  const std::vector<size_t> mine = eval::shard_positions_of(set, run);
  eval::require_renderable_scenes(set, mine, run.episodes_path);
  bool have_gt = false;
  const eval::GroundTruthMap gt = eval::load_ground_truth(run, &have_gt);

  meta.source = o.source;
  meta.episodes = run.episodes_path;
  meta.shard = std::to_string(run.shard_index) + "/" + std::to_string(run.shard_count) +
               (run.shard_by == eval::ShardBy::episode ? "" : " by scene");
  meta.limit = run.limit;
  // What the caller put in meta.run (the runtime: threads, context, ...) and what is known here.
  meta.run["max_steps"] = run.max_steps;
  meta.run["success_distance"] = run.success_distance;
  meta.run["camera"] = {{"width", run.camera.width},
                        {"height", run.camera.height},
                        {"hfov_deg", run.camera.hfov_deg}};
  meta.run["driver"] = driver::driver_options_json(driver.options());
  meta.run["expert_tolerance"] = o.expert.tolerance_turns;
  meta.run["expected"] = mine.size();
  CollectionWriter writer(run.out_dir, eval::shard_suffix(run.shard_index, run.shard_count), meta);

  int successes = 0, oracle = 0;
  for (const auto& e : writer.episodes()) {
    successes += e.result.success;
    oracle += e.result.os;
  }
  eval::ProgressBar bar(static_cast<int>(mine.size()), static_cast<int>(writer.done().size()),
                        run.progress, "collect " + o.source);
  CollectingAgent agent(driver, llm, o.source == "expert", o.expert);
  for (size_t k : mine) {
    const eval::Episode& ep = set.episodes[k];
    if (writer.done().count(ep.episode_id)) continue;
    const std::vector<eval::Point3> gt_locations = eval::gt_locations_of(ep, gt);
    eval::EvalOptions episode_options = run;
    episode_options.agent_name = "driver";
    eval::EpisodeRun result = eval::run_episode(ep, gt_locations, agent, episode_options);
    CollectedEpisode& record = agent.record();
    record.episode_id = ep.episode_id;
    record.scene_id = ep.scene_id;
    record.positions = std::move(result.positions);
    record.position_distances = std::move(result.distances);
    record.collision_steps = std::move(result.collision_steps);
    record.gt_locations = gt_locations;
    record.geodesic_distance = ep.geodesic_distance;
    record.success_distance = run.success_distance;
    record.result = std::move(result.result);
    record.result.agent = o.source == "expert" ? "expert" : "driver";
    successes += record.result.success;
    oracle += record.result.os;
    writer.append(std::move(record), agent.rows());
    bar.update(static_cast<int>(writer.done().size()), successes, oracle);
  }
  bar.finish();
  return static_cast<int>(writer.done().size());
}

}  // namespace edgevln::stop
