#include "train/rollout-recorder.h"

#include <algorithm>

#include "eval/baseline-agents.h"

namespace edgevln::train {

RolloutRecorder::RolloutRecorder(VisionEncoder& vision, Driver* student,
                                 const DriverOptions& options, const ExpertOptions& expert,
                                 int features_layer)
    : vision_(vision),
      student_(student),
      chunk_actions_(options.max_chunk_actions),
      expert_options_(expert),
      features_layer_(features_layer),
      schedule_{options.window_steps, options.memory_frames,
                options.constrain_to_actions ? options.max_chunk_actions : 0},
      prune_(options.prune),
      grid_(prune::token_grid(vision.tokens_per_frame())),
      expert_(eval::make_expert_agent(expert.follower)) {
  if (options.max_chunk_actions < 1)
    throw Error("train: max_chunk_actions " + std::to_string(options.max_chunk_actions) +
                ", expected >= 1");
  if (!(expert.takeover >= 0.0 && expert.takeover <= 1.0))
    throw Error("train: expert takeover probability " + std::to_string(expert.takeover) +
                ", expected 0..1");
  if (!(expert.noise >= 0.0 && expert.noise < 1.0))  // at 1 the expert never stops
    throw Error("train: expert noise probability " + std::to_string(expert.noise) +
                ", expected 0 <= p < 1");
}

void RolloutRecorder::reset(const eval::EpisodeContext& context) {
  expert_->reset(context);
  if (student_) student_->reset(context.episode.instruction_text);
  episode_ = {};
  episode_.episode_id = context.episode.episode_id;
  episode_.instruction = context.episode.instruction_text;
  episode_.features_layer = features_layer_;
  const uint64_t seed =
      expert_options_.seed ^ (0x9E3779B97F4A7C15ull * static_cast<uint64_t>(episode_.episode_id));
  takeover_draws_ = sim::Rng(seed);
  noise_draws_ = sim::Rng(seed ^ 0xA0761D6478BD642Full);
}

bool RolloutRecorder::expert_acts(int step) {
  if (!student_ || episode_.takeover_step >= 0) return true;
  if (step == 0 || step % schedule_.window_steps != 0 || expert_options_.takeover <= 0.0)
    return false;
  if (!takeover_draws_.chance(expert_options_.takeover)) return false;
  episode_.takeover_step = step;
  return true;
}

Action RolloutRecorder::with_noise(Action expert) {
  if (expert_options_.noise <= 0.0 || !noise_draws_.chance(expert_options_.noise)) return expert;
  static const Action kMoves[] = {Action::Forward, Action::TurnLeft, Action::TurnRight};
  std::vector<Action> others;
  for (Action a : kMoves)
    if (a != expert) others.push_back(a);
  return noise_draws_.pick(others);
}

Action RolloutRecorder::act(const Observation& observation) {
  const int step = static_cast<int>(episode_.steps.size());
  RecordedStep record;
  record.expert = expert_->act(observation);
  if (expert_acts(step)) {
    const int since = step - std::max(episode_.takeover_step, 0);
    record.by_expert = true;
    record.taken = with_noise(record.expert);
    episode_.noisy_steps += record.taken != record.expert ? 1 : 0;
    record.call = since % chunk_actions_ == 0;
  } else {
    StepResult result = student_->step(observation);
    record.taken = result.action;
    record.call = result.generated;
    record.chunk = std::move(result.chunk);
  }
  const bool memory_candidate = driver::may_become_memory(step, step, schedule_);
  if (record.call || memory_candidate) {
    std::vector<float> features;
    const bool keep = features_layer_ >= 0;
    record.embedding = vision_.encode(observation.rgb, nullptr, nullptr, keep ? &features : nullptr,
                                      features_layer_);
    if (keep)
      record.tower_features = std::make_shared<const std::vector<float>>(std::move(features));
  }
  if (memory_candidate && prune_.enabled && observation.has_depth && observation.has_pose) {
    record.cells = prune::compute_cell_voxels(observation, grid_, prune_);
    record.has_cells = true;
  }
  episode_.steps.push_back(std::move(record));
  return episode_.steps.back().taken;
}

RecordedEpisode RolloutRecorder::finish() {
  // The expert's chunk is what it then did (its noise included), padded with STOP when it stopped
  // inside it (a trained model always answers full chunks; STOP repeats where the state no longer
  // moves). Once the expert acts it acts to the end, so the steps after one of its calls are its
  // own.
  auto& steps = episode_.steps;
  for (size_t t = 0; t < steps.size(); ++t) {
    if (!steps[t].call || !steps[t].by_expert) continue;
    for (size_t k = t; k < t + static_cast<size_t>(chunk_actions_); ++k)
      steps[t].chunk.push_back(k < steps.size() ? steps[k].taken : Action::Stop);
  }
  return std::move(episode_);
}

}  // namespace edgevln::train
