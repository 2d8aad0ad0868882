#include "serve/metrics.h"

#include <cmath>
#include <cstdio>
#include <utility>

namespace edgevln::serve {

namespace {

std::string number(double value) {
  if (std::isnan(value)) return "NaN";
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.9g", value);
  return buffer;
}

void header(std::string& out, const char* name, const char* type, const char* help) {
  out += std::string("# HELP ") + name + " " + help + "\n# TYPE " + name + " " + type + "\n";
}

void sample(std::string& out, const std::string& name, const std::string& labels, double value) {
  out += name + (labels.empty() ? "" : "{" + labels + "}") + " " + number(value) + "\n";
}

const std::vector<double>& request_bounds() {
  static const std::vector<double> bounds = {0.001, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25,
                                             0.5,   1,     2.5,  5,     10,   30};
  return bounds;
}

}  // namespace

std::vector<double> Metrics::step_bounds() {
  return {0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10, 30};
}

Histogram::Histogram(std::vector<double> bounds)
    : bounds_(std::move(bounds)), counts_(bounds_.size() + 1, 0) {}

void Histogram::observe(double seconds) {
  size_t bucket = 0;
  while (bucket < bounds_.size() && seconds > bounds_[bucket]) ++bucket;
  ++counts_[bucket];
  sum_ += seconds;
  ++count_;
}

void Histogram::render(std::string& out, const std::string& name, const std::string& labels) const {
  const std::string prefix = labels.empty() ? "" : labels + ",";
  uint64_t cumulative = 0;
  for (size_t i = 0; i <= bounds_.size(); ++i) {
    cumulative += counts_[i];
    const std::string le = i < bounds_.size() ? number(bounds_[i]) : "+Inf";
    sample(out, name + "_bucket", prefix + "le=\"" + le + "\"", static_cast<double>(cumulative));
  }
  sample(out, name + "_sum", labels, sum_);
  sample(out, name + "_count", labels, static_cast<double>(count_));
}

void Metrics::count_step(const StepResult& step) {
  std::lock_guard<std::mutex> lock(mutex_);
  ++steps_;
  step_seconds_.observe(step.timings.total_ms / 1000.0);
  if (step.generated) {
    ++generations_;
    windows_ += step.window_start;
    generation_seconds_.observe(step.timings.total_ms / 1000.0);
    (step.window_start ? window_start_seconds_ : within_window_seconds_)
        .observe(step.timings.total_ms / 1000.0);
    redone_ += step.redone;
  }
  const StepTimings& t = step.timings;
  phase_seconds_["vision"] += t.vision_ms / 1000.0;
  phase_seconds_["prefill"] += t.prefill_ms / 1000.0;
  phase_seconds_["decode"] += t.decode_ms / 1000.0;
  phase_seconds_["prune"] += t.prune_ms / 1000.0;
  phase_seconds_["tap"] += t.tap_ms / 1000.0;
  phase_seconds_["stop_head"] += t.stop_head_ms / 1000.0;
  phase_seconds_["redo"] += t.redo_ms / 1000.0;
  phase_seconds_["wait"] += t.wait_ms / 1000.0;
  phase_seconds_["background"] += t.background_ms / 1000.0;
}

void Metrics::count_request(const std::string& route, int status, double seconds) {
  std::lock_guard<std::mutex> lock(mutex_);
  ++responses_[{route, status}];
  request_seconds_.try_emplace(route, request_bounds()).first->second.observe(seconds);
}

void Metrics::count_error(const std::string& kind) {
  std::lock_guard<std::mutex> lock(mutex_);
  ++errors_[kind];
}

void Metrics::count_session_created() {
  std::lock_guard<std::mutex> lock(mutex_);
  ++sessions_created_;
}

void Metrics::count_sessions_expired(size_t count) {
  std::lock_guard<std::mutex> lock(mutex_);
  sessions_expired_ += count;
}

std::string Metrics::render(const Gauges& gauges) const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::string out;
  header(out, "edgevln_steps_total", "counter", "Driver steps taken.");
  sample(out, "edgevln_steps_total", "", static_cast<double>(steps_));
  header(out, "edgevln_generations_total", "counter", "Steps that ran a model call.");
  sample(out, "edgevln_generations_total", "", static_cast<double>(generations_));
  header(out, "edgevln_windows_total", "counter", "Model calls that opened a KV window.");
  sample(out, "edgevln_windows_total", "", static_cast<double>(windows_));
  header(out, "edgevln_step_seconds", "histogram", "Driver time per step.");
  step_seconds_.render(out, "edgevln_step_seconds", "");
  header(out, "edgevln_generation_seconds", "histogram",
         "Driver time of steps that ran the model.");
  generation_seconds_.render(out, "edgevln_generation_seconds", "");
  header(out, "edgevln_time_to_action_seconds", "histogram",
         "From a frame that calls the model to its action, window starts apart.");
  window_start_seconds_.render(out, "edgevln_time_to_action_seconds", "call=\"window_start\"");
  within_window_seconds_.render(out, "edgevln_time_to_action_seconds", "call=\"within_window\"");
  header(out, "edgevln_redone_calls_total", "counter",
         "Model calls the redo guard computed the faithful way (docs/driver.md).");
  sample(out, "edgevln_redone_calls_total", "", static_cast<double>(redone_));
  header(out, "edgevln_phase_seconds_total", "counter", "Driver time by phase.");
  for (const auto& [phase, seconds] : phase_seconds_)
    sample(out, "edgevln_phase_seconds_total", "phase=\"" + phase + "\"", seconds);
  header(out, "edgevln_request_seconds", "histogram", "Request handling time by route.");
  for (const auto& [route, histogram] : request_seconds_)
    histogram.render(out, "edgevln_request_seconds", "route=\"" + route + "\"");
  header(out, "edgevln_responses_total", "counter", "Responses by route and status.");
  for (const auto& [key, count] : responses_)
    sample(out, "edgevln_responses_total",
           "route=\"" + key.first + "\",status=\"" + std::to_string(key.second) + "\"",
           static_cast<double>(count));
  header(out, "edgevln_errors_total", "counter", "Error responses by kind.");
  for (const auto& [kind, count] : errors_)
    sample(out, "edgevln_errors_total", "kind=\"" + kind + "\"", static_cast<double>(count));
  header(out, "edgevln_sessions_created_total", "counter", "Sessions created.");
  sample(out, "edgevln_sessions_created_total", "", static_cast<double>(sessions_created_));
  header(out, "edgevln_sessions_expired_total", "counter", "Sessions closed for being idle.");
  sample(out, "edgevln_sessions_expired_total", "", static_cast<double>(sessions_expired_));
  header(out, "edgevln_sessions", "gauge", "Open sessions.");
  sample(out, "edgevln_sessions", "", static_cast<double>(gauges.sessions));
  header(out, "edgevln_parked_context_bytes", "gauge",
         "KV cache bytes held by sessions that do not own the LLM now.");
  sample(out, "edgevln_parked_context_bytes", "", static_cast<double>(gauges.parked_context_bytes));
  header(out, "edgevln_context_switches_total", "counter",
         "Times the LLM's cache was handed from one session to another.");
  sample(out, "edgevln_context_switches_total", "", static_cast<double>(gauges.context_switches));
  header(out, "edgevln_resident_bytes", "gauge", "Process resident memory (VmRSS).");
  sample(out, "edgevln_resident_bytes", "", static_cast<double>(gauges.resident_bytes));
  const telemetry::PowerMode& mode = gauges.power_mode;
  header(out, "edgevln_power_mode_info", "gauge",
         "The board's nvpmodel power mode; \"unknown\" where it cannot be read.");
  sample(out, "edgevln_power_mode_info",
         "id=\"" + (mode.mode_id ? std::to_string(*mode.mode_id) : "unknown") + "\",name=\"" +
             (mode.mode_name.empty() ? "unknown" : mode.mode_name) + "\",cpu_governor=\"" +
             (mode.cpu_governor.empty() ? "unknown" : mode.cpu_governor) + "\"",
         1);
  header(out, "edgevln_clock_hertz", "gauge",
         "Current clock by domain (cpu_min/cpu_max over online cores, gpu, emc); NaN where it "
         "cannot be read.");
  const std::pair<const char*, const std::optional<uint64_t>*> clocks[] = {
      {"cpu_min", &mode.cpu_min_hz},
      {"cpu_max", &mode.cpu_max_hz},
      {"gpu", &mode.gpu_hz},
      {"emc", &mode.emc_hz}};
  for (const auto& [domain, hz] : clocks)
    sample(out, "edgevln_clock_hertz", std::string("domain=\"") + domain + "\"",
           *hz ? static_cast<double>(**hz) : std::nan(""));
  return out;
}

}  // namespace edgevln::serve
