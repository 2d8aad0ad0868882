// What one repeat of one configuration measured, as the per-configuration child process
// writes it and the parent reads it back (JSON, docs/benchmarking.md).
#pragma once

#include <nlohmann/json.hpp>

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "telemetry/memory-usage.h"
#include "telemetry/phase-stats.h"
#include "telemetry/power-mode.h"

namespace edgevln::bench {

// The step categories of telemetry::LatencySummary, in this order.
enum class Category { kAll, kGeneration, kWindowBoundary, kBuffered };
constexpr std::size_t kCategoryCount = 4;
constexpr std::array<const char*, kCategoryCount> kCategoryNames = {"all", "generation",
                                                                    "window_boundary", "buffered"};

// Mean milliseconds per step of one category (phases over every step of it, zeros included,
// so the phases plus untimed add up to the total).
struct CategoryMeans {
  std::size_t steps = 0;
  double total_ms = 0, untimed_ms = 0;
  std::array<double, telemetry::kPhaseCount> phase_ms{};
};
std::array<CategoryMeans, kCategoryCount> category_means(const telemetry::LatencySummary& s);
// {"steps", "total_ms", "untimed_ms", "phases_ms": {"vision": ..., ...}}
void to_json(nlohmann::json& j, const CategoryMeans& m);
CategoryMeans category_from_json(const nlohmann::json& j);  // throws json::exception
// {"all": CategoryMeans, "generation": ..., "window_boundary": ..., "buffered": ...}
nlohmann::json latency_json(const std::array<CategoryMeans, kCategoryCount>& categories);

// The whole-board channel of the preferred sensor over the replay, and at idle before it.
struct PowerMeasurement {
  std::string sensor, channel;
  double mean_watts = 0, joules = 0, seconds = 0, rate_hz = 0;
  std::optional<double> idle_watts;  // absent when idle was not measured
};

struct RepeatMeasurement {
  std::vector<telemetry::FileResidency> weights_before;  // page cache before the model loaded
  std::vector<telemetry::FileResidency> weights_after;   // after the replay (mapped weights)
  std::size_t steps = 0;
  std::vector<int> actions;  // edgevln::Action codes, one per step
  std::array<CategoryMeans, kCategoryCount> latency{};
  double replay_seconds = 0;                         // wall clock of the replay loop
  std::uint64_t vm_hwm_bytes = 0, vm_rss_bytes = 0;  // process, at the end of the replay
  std::uint64_t system_used_before_bytes = 0, system_used_peak_bytes = 0;
  std::optional<std::uint64_t> gpu_used_peak_bytes;  // absent without a GPU backend
  std::uint64_t observation_bytes = 0;    // decoded frames held for the replay (part of the RSS)
  std::optional<PowerMeasurement> power;  // absent without a sensor
  telemetry::PowerMode power_mode;        // read before the replay

  // Sensor statuses, devices, full latency statistics, power reports, per-step records.
  nlohmann::json detail = nlohmann::json::object();
};

// Fraction of the weight files' bytes resident in a residency list (1 for empty files).
double resident_fraction(const std::vector<telemetry::FileResidency>& files);

void to_json(nlohmann::json& j, const RepeatMeasurement& m);
// Throws edgevln::Error naming the missing or mistyped field.
RepeatMeasurement repeat_from_json(const nlohmann::json& j, const std::string& where);

}  // namespace edgevln::bench
