#include "driver/step-json.h"

#include <cmath>

namespace edgevln::driver {

nlohmann::json step_json(const StepResult& r) {
  nlohmann::json j = {
      {"step", r.step}, {"action", static_cast<int>(r.action)}, {"generated", r.generated}};
  if (r.generated) {
    std::vector<int> chunk;
    for (Action a : r.chunk) chunk.push_back(static_cast<int>(a));
    j["window_start"] = r.window_start;
    j["chunk"] = chunk;
    j["text"] = r.text;
    j["prefill_tokens"] = r.prefill_tokens;
    j["decode_steps"] = r.decode_steps;
    j["frames_encoded"] = r.frames_encoded;
    j["drafted_tokens"] = r.drafted_tokens;
    j["accepted_tokens"] = r.accepted_tokens;
    if (std::isfinite(r.decision_margin)) j["decision_margin"] = r.decision_margin;
    j["redone"] = r.redone;
    if (!std::isnan(r.stop_rank)) {
      j["stop_rank"] = r.stop_rank;
      j["stop_head_fired"] = r.stop_head_fired;
    }
    if (r.window_start)
      j["prune"] = {{"tokens_in", r.prune.tokens_in},
                    {"tokens_kept", r.prune.tokens_kept},
                    {"frames_in", r.prune.frames_in},
                    {"frames_dropped", r.prune.frames_dropped}};
  }
  j["ms"] = {{"vision", r.timings.vision_ms},
             {"prefill", r.timings.prefill_ms},
             {"decode", r.timings.decode_ms},
             {"prune", r.timings.prune_ms},
             {"tap", r.timings.tap_ms},
             {"stop_head", r.timings.stop_head_ms},
             {"redo", r.timings.redo_ms},
             {"wait", r.timings.wait_ms},
             {"background", r.timings.background_ms},
             {"total", r.timings.total_ms}};
  if (!r.features.empty()) j["feature_dim"] = r.features.front().size();
  return j;
}

nlohmann::json driver_options_json(const DriverOptions& o) {
  nlohmann::json j = {{"strategy", strategy_name(o.strategy)},
                      {"redo_margin", o.redo_margin},
                      {"window_steps", o.window_steps},
                      {"memory_frames", o.memory_frames},
                      {"max_new_tokens", o.max_new_tokens},
                      {"constrain_to_actions", o.constrain_to_actions},
                      {"chunk_actions", {o.min_chunk_actions, o.max_chunk_actions}},
                      {"restricted_head", o.restricted_head},
                      {"random_image_phrase", o.random_image_phrase},
                      {"phrase_seed", o.phrase_seed},
                      {"prune",
                       {{"enabled", o.prune.enabled},
                        {"voxel_size_m", o.prune.voxel_size_m},
                        {"bucket_steps", o.prune.bucket_steps},
                        {"min_kept_fraction", o.prune.min_kept_fraction},
                        {"max_depth_m", o.prune.max_depth_m}}}};
  if (o.stop_trigger)
    j["stop_trigger"] = {o.stop_trigger->threshold, o.stop_trigger->margin,
                         o.stop_trigger->min_steps};
  return j;
}

}  // namespace edgevln::driver
