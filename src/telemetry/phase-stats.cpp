#include "telemetry/phase-stats.h"

#include <edgevln/edgevln.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <numeric>

namespace edgevln::telemetry {

double percentile(std::vector<double> values, double p) {
  if (values.empty()) throw Error("percentile: expected at least one value, got none");
  if (!(p >= 0 && p <= 1))
    throw Error("percentile: expected p in [0, 1], got " + std::to_string(p));
  std::sort(values.begin(), values.end());
  const double rank = p * static_cast<double>(values.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(rank));
  const std::size_t hi = std::min(lo + 1, values.size() - 1);
  const double fraction = rank - static_cast<double>(lo);
  return values[lo] + fraction * (values[hi] - values[lo]);
}

std::string latency_summary(const std::vector<double>& ms) {
  if (ms.empty()) return "-";
  char text[96];
  std::snprintf(text, sizeof text, "%.1f / %.1f / %.1f", percentile(ms, 0.5), percentile(ms, 0.95),
                *std::max_element(ms.begin(), ms.end()));
  return text;
}

Stats compute_stats(std::vector<double> values) {
  Stats stats;
  stats.count = values.size();
  if (values.empty()) return stats;
  stats.mean =
      std::accumulate(values.begin(), values.end(), 0.0) / static_cast<double>(values.size());
  stats.max = *std::max_element(values.begin(), values.end());
  stats.p50 = percentile(values, 0.5);
  stats.p90 = percentile(std::move(values), 0.9);
  return stats;
}

namespace {

CategorySummary summarize(const std::vector<StepRecord>& records,
                          const std::function<bool(const StepRecord&)>& in_category) {
  std::vector<double> totals;
  std::vector<double> untimed;
  std::array<std::vector<double>, kPhaseCount> phases;
  for (const StepRecord& record : records) {
    if (!in_category(record)) continue;
    totals.push_back(record.total_seconds);
    untimed.push_back(record.untimed_seconds());
    for (std::size_t i = 0; i < kPhaseCount; ++i) phases[i].push_back(record.phase_seconds[i]);
  }
  CategorySummary summary;
  summary.steps = totals.size();
  summary.total = compute_stats(std::move(totals));
  summary.untimed = compute_stats(std::move(untimed));
  for (std::size_t i = 0; i < kPhaseCount; ++i) summary.phases[i] = compute_stats(phases[i]);
  return summary;
}

}  // namespace

LatencySummary PhaseAggregator::summary() const {
  LatencySummary summary;
  summary.all = summarize(records_, [](const StepRecord&) { return true; });
  summary.generation = summarize(records_, [](const StepRecord& r) {
    return r.kind == StepKind::kGeneration || r.kind == StepKind::kWindowBoundary;
  });
  summary.window_boundary =
      summarize(records_, [](const StepRecord& r) { return r.kind == StepKind::kWindowBoundary; });
  summary.buffered =
      summarize(records_, [](const StepRecord& r) { return r.kind == StepKind::kBuffered; });
  return summary;
}

void to_json(nlohmann::json& j, const Stats& stats) {
  j = nlohmann::json{{"count", stats.count}};
  auto ms = [&](double seconds) {
    return stats.count == 0 ? nlohmann::json() : nlohmann::json(seconds * 1e3);
  };
  j["mean_ms"] = ms(stats.mean);
  j["p50_ms"] = ms(stats.p50);
  j["p90_ms"] = ms(stats.p90);
  j["max_ms"] = ms(stats.max);
}

void to_json(nlohmann::json& j, const CategorySummary& summary) {
  nlohmann::json phases = nlohmann::json::object();
  for (Phase phase : kAllPhases)
    phases[phase_name(phase)] = summary.phases[static_cast<std::size_t>(phase)];
  j = nlohmann::json{{"steps", summary.steps},
                     {"total", summary.total},
                     {"untimed", summary.untimed},
                     {"phases", phases}};
}

void to_json(nlohmann::json& j, const LatencySummary& summary) {
  j = nlohmann::json{{"all", summary.all},
                     {"generation", summary.generation},
                     {"window_boundary", summary.window_boundary},
                     {"buffered", summary.buffered}};
}

}  // namespace edgevln::telemetry
