// The server's counters and latency histograms, rendered in Prometheus' text format
// (GET /metrics; names in docs/serving.md).
#pragma once

#include <edgevln/edgevln.h>

#include "telemetry/power-mode.h"

#include <cstdint>
#include <map>
#include <mutex>
#include <string>
#include <vector>

namespace edgevln::serve {

// Cumulative histogram over fixed upper bounds in seconds (+Inf implied).
class Histogram {
 public:
  explicit Histogram(std::vector<double> bounds);
  void observe(double seconds);
  // Appends the _bucket, _sum and _count lines; `labels` is empty or `key="value"`.
  void render(std::string& out, const std::string& name, const std::string& labels) const;

 private:
  std::vector<double> bounds_;
  std::vector<uint64_t> counts_;  // per bound, not cumulative; the last is +Inf
  double sum_ = 0;
  uint64_t count_ = 0;
};

// Values the metrics page reads from elsewhere at render time.
struct Gauges {
  size_t sessions = 0;
  size_t parked_context_bytes = 0;
  uint64_t context_switches = 0;
  uint64_t resident_bytes = 0;
  telemetry::PowerMode power_mode;  // read per scrape: modes and clocks change under load
};

class Metrics {
 public:
  void count_step(const StepResult& step);
  void count_request(const std::string& route, int status, double seconds);
  void count_error(const std::string& kind);
  void count_session_created();
  void count_sessions_expired(size_t count);
  std::string render(const Gauges& gauges) const;

 private:
  mutable std::mutex mutex_;
  uint64_t steps_ = 0, generations_ = 0, windows_ = 0, redone_ = 0, sessions_created_ = 0,
           sessions_expired_ = 0;
  std::map<std::string, double> phase_seconds_;                // vision, prefill, decode, ...
  std::map<std::string, uint64_t> errors_;                     // by kind
  std::map<std::pair<std::string, int>, uint64_t> responses_;  // by route and status
  std::map<std::string, Histogram> request_seconds_;           // by route
  static std::vector<double> step_bounds();  // seconds, for the driver's histograms
  Histogram step_seconds_{step_bounds()};
  Histogram generation_seconds_{step_bounds()};
  Histogram window_start_seconds_{step_bounds()};
  Histogram within_window_seconds_{step_bounds()};
};

}  // namespace edgevln::serve
