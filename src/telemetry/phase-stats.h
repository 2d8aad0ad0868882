// Aggregates StepRecords into mean/p50/p90/max per phase for all steps (the amortized
// per-step latency), generation steps, window-boundary steps and buffered steps.
#pragma once

#include "telemetry/phase-timer.h"

#include <nlohmann/json_fwd.hpp>

#include <array>
#include <cstddef>
#include <string>
#include <vector>

namespace edgevln::telemetry {

struct Stats {
  std::size_t count = 0;
  double mean = 0;
  double p50 = 0;
  double p90 = 0;
  double max = 0;
};

// Percentiles interpolate linearly between closest ranks (rank = p * (n - 1), NumPy's
// default). An empty input gives count 0 and zeros (serialized as nulls).
Stats compute_stats(std::vector<double> values);
double percentile(std::vector<double> values, double p);  // p in [0, 1]; throws when empty
// "p50 / p95 / max" of milliseconds to one decimal, "-" when empty.
std::string latency_summary(const std::vector<double>& ms);

struct CategorySummary {
  std::size_t steps = 0;
  Stats total;    // seconds per step, begin_step..end_step
  Stats untimed;  // total minus phases
  // Per phase over every step of the category, zeros included where the phase did not run,
  // so phase means add up (with untimed) to the mean step time.
  std::array<Stats, kPhaseCount> phases{};
};

struct LatencySummary {
  CategorySummary all;              // amortized over every step
  CategorySummary generation;       // kGeneration and kWindowBoundary
  CategorySummary window_boundary;  // kWindowBoundary only
  CategorySummary buffered;         // kBuffered only
};

class PhaseAggregator {
 public:
  void add(const StepRecord& record) { records_.push_back(record); }
  const std::vector<StepRecord>& records() const { return records_; }
  LatencySummary summary() const;
  void clear() { records_.clear(); }

 private:
  std::vector<StepRecord> records_;
};

// JSON in milliseconds: {"count", "mean_ms", "p50_ms", "p90_ms", "max_ms"}.
void to_json(nlohmann::json& j, const Stats& stats);
// {"steps", "total": Stats, "untimed": Stats, "phases": {"vision": Stats, ...}}
void to_json(nlohmann::json& j, const CategorySummary& summary);
// {"all", "generation", "window_boundary", "buffered"}
void to_json(nlohmann::json& j, const LatencySummary& summary);

}  // namespace edgevln::telemetry
