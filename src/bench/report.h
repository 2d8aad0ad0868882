// The bench's outputs: the printed table (the paper's Table I(a) columns), the per-phase
// breakdown, bench.csv, phases.csv and bench.json (docs/benchmarking.md).
#pragma once

#include <nlohmann/json.hpp>

#include <string>
#include <vector>

#include "bench/summary.h"

namespace edgevln::bench {

// What every configuration shared: the replayed frames and how the repeats ran.
struct BenchInfo {
  std::string frames;
  std::size_t frame_count = 0;  // frames replayed per repeat
  std::string instruction;
  int repeats = 0;
  double residency_tolerance = 0;
  double idle_seconds = 0;
  double power_rate_hz = 0;
  double action_period_ms = 0;
};

// Power columns read "absent" when no sensor gave a whole-board reading, never 0.
std::string format_table(const std::vector<ConfigSummary>& rows);
// Amortized milliseconds per step by phase, one line per configuration.
std::string format_phases(const std::vector<ConfigSummary>& rows);

std::string summary_csv(const std::vector<ConfigSummary>& rows);
// config,category,steps,phase,mean_ms: every phase plus untimed and total, per category.
std::string phases_csv(const std::vector<ConfigSummary>& rows);
nlohmann::json bench_json(const BenchInfo& info, const std::vector<ConfigSummary>& rows);

}  // namespace edgevln::bench
