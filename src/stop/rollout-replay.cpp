#include "stop/rollout-replay.h"

#include <algorithm>

#include "eval/metrics.h"
#include "stop/head-file.h"
#include "stop/head-inputs.h"
#include "stop/stop-trigger.h"

namespace edgevln::stop {

void require_same_backbone(const StopHead& head, const Collection& col) {
  const HeadConfig c = read_head_file(head.path()).config;
  const CollectionMeta& m = col.meta();
  const auto check = [&](const char* field, const std::string& found, const std::string& name,
                         const std::string& expected, const std::string& expected_name) {
    if (found.empty() || found == expected) return;  // a head without provenance: not checked
    throw Error(head.path() + ": edgevln.stop_head.backbone." + field + ": found " +
                found.substr(0, 16) + "... (" + name + "), expected " + expected.substr(0, 16) +
                "... (" + expected_name + "), the backbone of " + col.where() +
                ": a head ranks the features of the backbone it was trained on");
  };
  check("llm_sha256", c.backbone_llm_sha256, c.backbone_llm, m.llm_sha256, m.llm);
  check("vision_sha256", c.backbone_vision_sha256, c.backbone_vision, m.vision_sha256, m.vision);
}

std::vector<std::vector<float>> rank_episodes(const StopHead& head, const Collection& col) {
  const CollectionMeta& m = col.meta();
  if (m.source != "own")
    throw Error(
        col.where() + ": source '" + m.source +
        "': replaying a stop head needs the backbone's own rollouts (collect --source own)");
  check_head_fits(head, head.path(), m.llm_width, m.llm_layers, m.tower_width);
  const int hidden_at = head.tap_layer() >= 1 ? col.hidden_offset(head.tap_layer()) : 0;
  std::vector<std::vector<float>> ranks;
  for (size_t i = 0; i < col.episodes().size(); ++i) {
    auto episode = head.begin_episode();
    std::vector<float> r;
    for (size_t k = 0; k < col.episodes()[i].decisions(); ++k) {
      StopHeadInputs in;
      const float* row = col.decision(i, k);
      if (head.tap_layer() >= 1) in.hidden = row + hidden_at;
      if (head.vision_width() > 0) in.vision = row + col.vision_offset();
      if (head.instruction_width() > 0) in.instruction = col.instruction(i);
      r.push_back(episode->rank(in));
    }
    ranks.push_back(std::move(r));
  }
  return ranks;
}

int first_firing(const std::vector<float>& ranks, const StopTrigger& trigger) {
  TriggerState state(trigger);
  for (size_t k = 0; k < ranks.size(); ++k)
    if (state.update(ranks[k])) return static_cast<int>(k);
  return -1;
}

eval::EpisodeResult replay_episode(const CollectedEpisode& e, int fired, const std::string& agent) {
  eval::EpisodeResult r = e.result;
  r.agent = agent;
  if (fired < 0) return r;
  const int step = e.decision_steps.at(static_cast<size_t>(fired));
  eval::Trajectory t;
  t.positions.assign(e.positions.begin(), e.positions.begin() + step + 1);
  t.distances_to_goal.assign(e.position_distances.begin(), e.position_distances.begin() + step + 1);
  t.stop_called = true;
  t.steps = step + 1;
  const eval::EpisodeMetrics m =
      eval::compute_metrics(t, e.geodesic_distance, e.gt_locations, e.success_distance);
  r.actions.resize(static_cast<size_t>(step));
  r.actions.push_back(static_cast<int>(Action::Stop));
  r.success = m.success;
  r.os = m.oracle_success;
  r.spl = m.spl;
  r.ne = m.ne;
  r.tl = m.tl;
  r.ndtw = m.ndtw;
  r.steps = m.steps;
  r.stop_called = true;
  r.collisions = static_cast<int>(std::count_if(e.collision_steps.begin(), e.collision_steps.end(),
                                                [step](int s) { return s < step; }));
  return r;
}

std::vector<TriggerScore> score_triggers(const Collection& col,
                                         const std::vector<std::vector<float>>& ranks,
                                         const TriggerGrid& grid) {
  std::vector<TriggerScore> scores;
  for (float threshold : grid.thresholds)
    for (float margin : grid.margins)
      for (int min_steps : grid.min_steps) {
        TriggerScore s;
        s.trigger = {threshold, margin, min_steps};
        std::vector<eval::EpisodeResult> results;
        for (size_t i = 0; i < col.episodes().size(); ++i) {
          const CollectedEpisode& e = col.episodes()[i];
          const int fired = first_firing(ranks[i], s.trigger);
          results.push_back(replay_episode(e, fired, "replay"));
          s.fired += fired >= 0;
          s.corrected += results.back().success && !e.result.success;
          s.broken += !results.back().success && e.result.success;
        }
        s.summary = eval::summarize(results, static_cast<int>(results.size()));
        scores.push_back(s);
      }
  return scores;
}

const TriggerScore& best_trigger(const std::vector<TriggerScore>& scores) {
  if (scores.empty()) throw Error("stop-head tune: an empty trigger grid");
  const TriggerScore* best = &scores.front();
  for (const TriggerScore& s : scores) {
    const auto& a = s.summary;
    const auto& b = best->summary;
    if (a.success > b.success || (a.success == b.success && a.spl > b.spl) ||
        (a.success == b.success && a.spl == b.spl && a.ne < b.ne))
      best = &s;
  }
  return *best;
}

}  // namespace edgevln::stop
