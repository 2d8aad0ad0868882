#include "bench/measurement.h"

#include <edgevln/edgevln.h>

namespace edgevln::bench {

namespace {

CategoryMeans means_of(const telemetry::CategorySummary& c) {
  CategoryMeans m;
  m.steps = c.steps;
  m.total_ms = c.total.mean * 1e3;
  m.untimed_ms = c.untimed.mean * 1e3;
  for (size_t p = 0; p < telemetry::kPhaseCount; ++p) m.phase_ms[p] = c.phases[p].mean * 1e3;
  return m;
}

std::vector<telemetry::FileResidency> files_from_json(const nlohmann::json& j) {
  std::vector<telemetry::FileResidency> files;
  for (const auto& f : j)
    files.push_back({f.at("path").get<std::string>(), f.at("bytes").get<std::uint64_t>(),
                     f.at("resident_bytes").get<std::uint64_t>()});
  return files;
}

template <typename T>
nlohmann::json optional_json(const std::optional<T>& value) {
  return value ? nlohmann::json(*value) : nlohmann::json(nullptr);
}

}  // namespace

std::array<CategoryMeans, kCategoryCount> category_means(const telemetry::LatencySummary& s) {
  return {means_of(s.all), means_of(s.generation), means_of(s.window_boundary),
          means_of(s.buffered)};
}

CategoryMeans category_from_json(const nlohmann::json& j) {
  CategoryMeans m;
  m.steps = j.at("steps").get<size_t>();
  m.total_ms = j.at("total_ms").get<double>();
  m.untimed_ms = j.at("untimed_ms").get<double>();
  for (size_t p = 0; p < telemetry::kPhaseCount; ++p)
    m.phase_ms[p] = j.at("phases_ms").at(telemetry::phase_name(telemetry::kAllPhases[p]));
  return m;
}

nlohmann::json latency_json(const std::array<CategoryMeans, kCategoryCount>& categories) {
  nlohmann::json latency = nlohmann::json::object();
  for (size_t c = 0; c < kCategoryCount; ++c) latency[kCategoryNames[c]] = categories[c];
  return latency;
}

void to_json(nlohmann::json& j, const CategoryMeans& m) {
  nlohmann::json phases = nlohmann::json::object();
  for (size_t p = 0; p < telemetry::kPhaseCount; ++p)
    phases[telemetry::phase_name(telemetry::kAllPhases[p])] = m.phase_ms[p];
  j = nlohmann::json{{"steps", m.steps},
                     {"total_ms", m.total_ms},
                     {"untimed_ms", m.untimed_ms},
                     {"phases_ms", phases}};
}

double resident_fraction(const std::vector<telemetry::FileResidency>& files) {
  std::uint64_t bytes = 0, resident = 0;
  for (const auto& f : files) {
    bytes += f.bytes;
    resident += f.resident_bytes;
  }
  return bytes == 0 ? 1.0 : static_cast<double>(resident) / static_cast<double>(bytes);
}

void to_json(nlohmann::json& j, const RepeatMeasurement& m) {
  const nlohmann::json latency = latency_json(m.latency);
  nlohmann::json power = nullptr;
  if (m.power)
    power = {{"sensor", m.power->sensor},
             {"channel", m.power->channel},
             {"mean_watts", m.power->mean_watts},
             {"joules", m.power->joules},
             {"seconds", m.power->seconds},
             {"rate_hz", m.power->rate_hz},
             {"idle_watts", optional_json(m.power->idle_watts)}};
  j = nlohmann::json{{"weights_before", m.weights_before},
                     {"weights_after", m.weights_after},
                     {"steps", m.steps},
                     {"actions", m.actions},
                     {"latency", latency},
                     {"replay_seconds", m.replay_seconds},
                     {"vm_hwm_bytes", m.vm_hwm_bytes},
                     {"vm_rss_bytes", m.vm_rss_bytes},
                     {"system_used_before_bytes", m.system_used_before_bytes},
                     {"system_used_peak_bytes", m.system_used_peak_bytes},
                     {"gpu_used_peak_bytes", optional_json(m.gpu_used_peak_bytes)},
                     {"observation_bytes", m.observation_bytes},
                     {"power", power},
                     {"power_mode", m.power_mode},
                     {"detail", m.detail}};
}

RepeatMeasurement repeat_from_json(const nlohmann::json& j, const std::string& where) {
  try {
    RepeatMeasurement m;
    m.weights_before = files_from_json(j.at("weights_before"));
    m.weights_after = files_from_json(j.at("weights_after"));
    m.steps = j.at("steps").get<size_t>();
    m.actions = j.at("actions").get<std::vector<int>>();
    for (size_t c = 0; c < kCategoryCount; ++c)
      m.latency[c] = category_from_json(j.at("latency").at(kCategoryNames[c]));
    m.replay_seconds = j.at("replay_seconds").get<double>();
    m.vm_hwm_bytes = j.at("vm_hwm_bytes").get<std::uint64_t>();
    m.vm_rss_bytes = j.at("vm_rss_bytes").get<std::uint64_t>();
    m.system_used_before_bytes = j.at("system_used_before_bytes").get<std::uint64_t>();
    m.system_used_peak_bytes = j.at("system_used_peak_bytes").get<std::uint64_t>();
    if (!j.at("gpu_used_peak_bytes").is_null())
      m.gpu_used_peak_bytes = j["gpu_used_peak_bytes"].get<std::uint64_t>();
    m.observation_bytes = j.at("observation_bytes").get<std::uint64_t>();
    if (const auto& p = j.at("power"); !p.is_null()) {
      PowerMeasurement power;
      power.sensor = p.at("sensor").get<std::string>();
      power.channel = p.at("channel").get<std::string>();
      power.mean_watts = p.at("mean_watts").get<double>();
      power.joules = p.at("joules").get<double>();
      power.seconds = p.at("seconds").get<double>();
      power.rate_hz = p.at("rate_hz").get<double>();
      if (!p.at("idle_watts").is_null()) power.idle_watts = p["idle_watts"].get<double>();
      m.power = power;
    }
    m.power_mode = j.at("power_mode").get<telemetry::PowerMode>();
    m.detail = j.at("detail");
    if (m.actions.size() != m.steps)
      throw Error("expected one action per step (" + std::to_string(m.steps) + "), found " +
                  std::to_string(m.actions.size()));
    return m;
  } catch (const nlohmann::json::exception& e) {
    throw Error(where + ": not a bench repeat result (" + e.what() + ")");
  } catch (const Error& e) {
    throw Error(where + ": " + e.what());
  }
}

}  // namespace edgevln::bench
