#include "bench/summary.h"

#include <edgevln/edgevln.h>

#include <algorithm>
#include <cmath>

namespace edgevln::bench {

namespace {

double mean_of(const std::vector<RepeatMeasurement>& repeats,
               double (*value)(const RepeatMeasurement&)) {
  double sum = 0;
  for (const auto& r : repeats) sum += value(r);
  return sum / static_cast<double>(repeats.size());
}

// The first step where a repeat's actions differ from repeat 1's, as text; empty if none.
std::string first_mismatch(const std::vector<RepeatMeasurement>& repeats) {
  const auto& reference = repeats.front().actions;
  for (size_t r = 1; r < repeats.size(); ++r) {
    const auto& actions = repeats[r].actions;
    for (size_t i = 0; i < reference.size(); ++i) {
      if (actions[i] == reference[i]) continue;
      return "repeat " + std::to_string(r + 1) + " step " + std::to_string(i) + ": " +
             action_name(static_cast<Action>(actions[i])) + " vs " +
             action_name(static_cast<Action>(reference[i])) + " in repeat 1";
    }
  }
  return "";
}

}  // namespace

RepeatSelection select_repeat(double idle_fraction, const std::vector<double>& start_fractions,
                              double tolerance) {
  if (start_fractions.empty()) throw Error("select_repeat: expected at least one repeat");
  RepeatSelection closest;
  double best = std::abs(start_fractions[0] - idle_fraction);
  for (size_t i = 0; i < start_fractions.size(); ++i) {
    const double distance = std::abs(start_fractions[i] - idle_fraction);
    if (distance <= tolerance) return {i, true};
    if (distance < best) {
      best = distance;
      closest.index = i;
    }
  }
  return closest;
}

ConfigSummary summarize(const Configuration& config, double idle_fraction,
                        std::vector<RepeatMeasurement> repeats, double tolerance) {
  const std::string where = configuration_label(config);
  if (repeats.empty()) throw Error(where + ": expected at least one repeat, found none");
  ConfigSummary s;
  s.config = config;
  s.steps = repeats.front().steps;
  for (const auto& r : repeats)
    if (r.steps != s.steps)
      throw Error(where + ": expected every repeat to replay " + std::to_string(s.steps) +
                  " steps, one replayed " + std::to_string(r.steps));
  for (const auto& f : repeats.front().weights_before) s.size_bytes += f.bytes;
  s.idle_resident_fraction = idle_fraction;
  for (const auto& r : repeats)
    s.start_resident_fractions.push_back(resident_fraction(r.weights_before));
  s.selected = select_repeat(idle_fraction, s.start_resident_fractions, tolerance);
  const auto& chosen = repeats[s.selected.index];
  s.peak_rss_bytes = chosen.vm_hwm_bytes;
  s.system_used_peak_bytes = chosen.system_used_peak_bytes;
  s.gpu_used_peak_bytes = chosen.gpu_used_peak_bytes;
  s.power_mode = chosen.power_mode;

  const double n = static_cast<double>(repeats.size());
  for (size_t c = 0; c < kCategoryCount; ++c) {
    CategoryMeans& m = s.latency[c];
    m.steps = repeats.front().latency[c].steps;
    for (const auto& r : repeats) {
      m.total_ms += r.latency[c].total_ms / n;
      m.untimed_ms += r.latency[c].untimed_ms / n;
      for (size_t p = 0; p < telemetry::kPhaseCount; ++p)
        m.phase_ms[p] += r.latency[c].phase_ms[p] / n;
    }
  }
  s.step_ms_min = s.step_ms_max = repeats.front().latency[0].total_ms;
  for (const auto& r : repeats) {
    s.step_ms_min = std::min(s.step_ms_min, r.latency[0].total_ms);
    s.step_ms_max = std::max(s.step_ms_max, r.latency[0].total_ms);
  }

  const bool all_power =
      std::all_of(repeats.begin(), repeats.end(),
                  [](const RepeatMeasurement& r) { return r.power.has_value(); });
  if (all_power) {
    s.power_sensor = repeats.front().power->sensor + ":" + repeats.front().power->channel;
    s.mean_watts = mean_of(repeats, [](const RepeatMeasurement& r) { return r.power->mean_watts; });
    s.energy_per_step_joules = mean_of(repeats, [](const RepeatMeasurement& r) {
      return r.power->joules / static_cast<double>(r.steps);
    });
    if (std::all_of(repeats.begin(), repeats.end(),
                    [](const RepeatMeasurement& r) { return r.power->idle_watts.has_value(); }))
      s.idle_watts =
          mean_of(repeats, [](const RepeatMeasurement& r) { return *r.power->idle_watts; });
  }
  s.action_mismatch = first_mismatch(repeats);
  s.actions_consistent = s.action_mismatch.empty();
  s.repeats = std::move(repeats);
  return s;
}

}  // namespace edgevln::bench
