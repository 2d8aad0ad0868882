#include "bench/replay.h"

#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <memory>
#include <optional>
#include <thread>

#include "common/elapsed.h"
#include "telemetry/gpu-memory.h"
#include "telemetry/phase-stats.h"
#include "telemetry/power-mode.h"
#include "telemetry/power-sampler.h"

namespace edgevln::bench {

namespace {

using telemetry::Phase;

std::optional<std::uint64_t> gpu_used_bytes() {
  const auto gpus = telemetry::read_gpu_memory();
  if (gpus.empty()) return std::nullopt;
  std::uint64_t used = 0;
  for (const auto& g : gpus) used += g.used_bytes;
  return used;
}

std::uint64_t image_bytes(const Observation& o) {
  return o.rgb.rgb.size() + o.depth.metres.size() * sizeof(float);
}

// The whole-board channel of a report; nullopt when the sensor has none.
std::optional<telemetry::ChannelEnergy> board_channel(const telemetry::EnergyReport& report) {
  if (!report.total_channel) return std::nullopt;
  return report.channels.at(*report.total_channel);
}

}  // namespace

telemetry::StepRecord step_record(const StepResult& step) {
  telemetry::StepRecord r;
  r.step = static_cast<size_t>(step.step);
  r.kind = !step.generated     ? telemetry::StepKind::kBuffered
           : step.window_start ? telemetry::StepKind::kWindowBoundary
                               : telemetry::StepKind::kGeneration;
  const auto set = [&r](Phase p, double ms) { r.phase_seconds[static_cast<size_t>(p)] = ms / 1e3; };
  const StepTimings& t = step.timings;
  set(Phase::kVision, t.vision_ms);
  set(Phase::kPrefill, t.prefill_ms);
  set(Phase::kDecode, t.decode_ms);
  set(Phase::kPrune, t.prune_ms);
  set(Phase::kStopHead, t.stop_head_ms);
  const double timed = t.vision_ms + t.prefill_ms + t.decode_ms + t.prune_ms + t.stop_head_ms;
  set(Phase::kBuffered, step.generated ? 0 : std::max(0.0, t.total_ms - timed));
  r.total_seconds = t.total_ms / 1e3;
  return r;
}

RepeatMeasurement measure_replay(Driver& driver, const eval::FrameDirectory& frames,
                                 std::vector<telemetry::FileResidency> weights_before,
                                 const ReplayOptions& options) {
  if (frames.instruction().empty())
    throw Error(frames.path() + "/meta.json: expected an instruction, found none");
  const size_t count =
      options.max_frames == 0 ? frames.size() : std::min(frames.size(), options.max_frames);
  if (count == 0) throw Error(frames.path() + ": expected at least one frame, found none");

  RepeatMeasurement m;
  m.weights_before = std::move(weights_before);
  std::vector<Observation> observations;
  for (size_t i = 0; i < count; ++i) {
    observations.push_back(frames.load(i));
    m.observation_bytes += image_bytes(observations.back());
  }

  auto detected = telemetry::detect_power_sensors(options.sensors);
  nlohmann::json statuses = nlohmann::json::array();
  for (const auto& s : detected.status) statuses.push_back(s);
  nlohmann::json devices = telemetry::backend_devices();
  m.detail["sensors"] = statuses;
  m.detail["backend_devices"] = devices;
  telemetry::PowerSensor* sensor = detected.preferred();

  telemetry::PowerModeOptions mode_options;
  mode_options.root = options.sensors.root;
  m.power_mode = telemetry::read_power_mode(mode_options);

  m.system_used_before_bytes = telemetry::read_system_memory().used_bytes;
  m.system_used_peak_bytes = m.system_used_before_bytes;
  m.gpu_used_peak_bytes = gpu_used_bytes();

  std::optional<telemetry::EnergyReport> idle;
  telemetry::PowerSamplerOptions sampler_options;
  sampler_options.rate_hz = options.power_rate_hz;
  if (sensor && options.idle_seconds > 0)
    idle = telemetry::measure_idle(*sensor, options.idle_seconds, sampler_options);
  std::unique_ptr<telemetry::PowerSampler> sampler;
  if (sensor) {
    sampler = std::make_unique<telemetry::PowerSampler>(*sensor, sampler_options);
    sampler->start();
  }

  telemetry::PhaseAggregator phases;
  nlohmann::json steps = nlohmann::json::array();
  const bool tty = isatty(fileno(stderr));
  const auto start = Clock::now();
  driver.reset(frames.instruction());
  for (size_t i = 0; i < count; ++i) {
    const StepResult step = driver.step(observations[i]);
    const auto record = step_record(step);
    phases.add(record);
    m.actions.push_back(static_cast<int>(step.action));
    nlohmann::json line = record;
    line["action"] = action_name(step.action);
    steps.push_back(line);
    m.system_used_peak_bytes =
        std::max(m.system_used_peak_bytes, telemetry::read_system_memory().used_bytes);
    if (m.gpu_used_peak_bytes)
      m.gpu_used_peak_bytes = std::max(*m.gpu_used_peak_bytes, *gpu_used_bytes());
    if (tty || (i + 1) % 25 == 0 || i + 1 == count)
      std::fprintf(stderr, "%s  step %zu/%zu%s", tty ? "\r" : "", i + 1, count, tty ? "" : "\n");
    std::this_thread::sleep_for(
        std::chrono::duration<double, std::milli>(options.action_period_ms));
  }
  m.replay_seconds = ms_since(start) / 1e3;
  std::optional<telemetry::EnergyReport> run;
  if (sampler) run = sampler->stop();
  if (tty) std::fprintf(stderr, "\n");

  m.steps = count;
  const auto summary = phases.summary();
  m.latency = category_means(summary);
  const auto process = telemetry::read_process_memory();
  m.vm_hwm_bytes = process.hwm_bytes;
  m.vm_rss_bytes = process.rss_bytes;
  for (const auto& f : m.weights_before)
    m.weights_after.push_back(telemetry::file_residency(f.path));
  m.detail["latency"] = summary;
  const DriverMemory held = driver.memory();
  m.detail["driver_memory"] = {{"frames", held.frames},
                               {"cached_embedding_bytes", held.cached_embedding_bytes},
                               {"cached_image_bytes", held.cached_image_bytes},
                               {"redo_log_bytes", held.redo_log_bytes},
                               {"prefix_rows_bytes", held.prefix_rows_bytes}};
  m.detail["steps"] = steps;

  if (run) {
    m.detail["power"] = telemetry::power_json(*run, idle);
    if (const auto board = board_channel(*run)) {
      PowerMeasurement p;
      p.sensor = run->sensor;
      p.channel = board->name;
      p.mean_watts = board->mean_watts;
      p.joules = board->joules;
      p.seconds = run->seconds;
      p.rate_hz = run->rate_hz;
      if (idle) p.idle_watts = board_channel(*idle)->mean_watts;
      m.power = p;
    }
  }
  return m;
}

}  // namespace edgevln::bench
