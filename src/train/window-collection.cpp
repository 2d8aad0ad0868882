#include "train/window-collection.h"

#include "eval/progress-bar.h"

namespace edgevln::train {

CollectionStats collect_windows(const std::vector<eval::Episode>& episodes, VisionEncoder& vision,
                                Driver* student, const ExpertOptions& expert,
                                const WindowSequenceBuilder& builder,
                                const eval::EvalOptions& rollout, const std::string& label,
                                bool progress, std::vector<TrainingSequence>* out) {
  RolloutRecorder recorder(vision, student, builder.options(), expert, builder.features_layer());
  CollectionStats stats;
  eval::ProgressBar bar(static_cast<int>(episodes.size()), 0, progress, label);
  for (const auto& episode : episodes) {
    const auto run = eval::run_episode(episode, {}, recorder, rollout);
    const RecordedEpisode recorded = recorder.finish();
    stats.takeovers += recorded.takeover_step >= 0 ? 1 : 0;
    stats.noisy_steps += recorded.noisy_steps;
    const auto windows = builder.build(recorded);
    for (const auto& w : windows) stats.labels += w.labels.size();
    stats.windows += windows.size();
    stats.steps += run.result.actions.size();
    out->insert(out->end(), windows.begin(), windows.end());
    ++stats.episodes;
    stats.successes += run.result.success ? 1 : 0;
    bar.update(stats.episodes, stats.successes, stats.successes);
  }
  bar.finish();
  return stats;
}

}  // namespace edgevln::train
