// The repeats of one configuration folded into one row: means over repeats, peak memory
// from the repeat whose start matched idle residency, and whether the actions agreed.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "bench/measurement.h"
#include "bench/sweep.h"

namespace edgevln::bench {

// The paper's rule (docs/benchmarking.md): peak resident memory comes from the repeat whose
// starting residency of the weight files matched their idle residency (measured once before
// the bench ran anything), because page cache carried over from an earlier run inflates it.
// The first repeat within `tolerance` (a fraction of the weight bytes) of idle is taken;
// when none is, the closest (earliest on a tie) and matched_idle is false.
struct RepeatSelection {
  std::size_t index = 0;
  bool matched_idle = false;
};
RepeatSelection select_repeat(double idle_fraction, const std::vector<double>& start_fractions,
                              double tolerance);

struct ConfigSummary {
  Configuration config;
  std::uint64_t size_bytes = 0;  // LLM + vision GGUF file bytes
  double idle_resident_fraction = 0;
  std::vector<double> start_resident_fractions;  // per repeat
  RepeatSelection selected;
  // From the selected repeat.
  std::uint64_t peak_rss_bytes = 0, system_used_peak_bytes = 0;
  std::optional<std::uint64_t> gpu_used_peak_bytes;
  telemetry::PowerMode power_mode;
  // Means over the repeats.
  std::size_t steps = 0;
  std::array<CategoryMeans, kCategoryCount> latency{};
  double step_ms_min = 0, step_ms_max = 0;  // run-to-run spread of the amortized latency
  // Present only when every repeat had a whole-board power reading.
  std::optional<std::string> power_sensor;
  std::optional<double> mean_watts, energy_per_step_joules, idle_watts;
  bool actions_consistent = true;
  std::string action_mismatch;  // "repeat 2 step 14: forward vs turn_left" when not
  std::vector<RepeatMeasurement> repeats;
};

// Throws edgevln::Error when there are no repeats or their step counts differ.
ConfigSummary summarize(const Configuration& config, double idle_fraction,
                        std::vector<RepeatMeasurement> repeats, double tolerance);

}  // namespace edgevln::bench
