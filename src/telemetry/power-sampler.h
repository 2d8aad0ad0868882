// Turns sensor readings into energy: a deterministic integrator fed (time, values) pairs,
// and a thread that feeds it from a PowerSensor at a fixed rate (>= 100 Hz by default).
#pragma once

#include "telemetry/power-sensor.h"

#include <nlohmann/json_fwd.hpp>

#include <atomic>
#include <condition_variable>
#include <cstddef>
#include <exception>
#include <functional>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

namespace edgevln::telemetry {

struct ChannelEnergy {
  std::string name;
  double joules = 0;
  double mean_watts = 0;             // joules / seconds (0 when seconds == 0)
  std::optional<double> peak_watts;  // highest sample; instantaneous sensors only
};

struct EnergyReport {
  std::string sensor;
  SensorKind kind = SensorKind::kInstantPower;
  double seconds = 0;  // first to last sample
  std::size_t samples = 0;
  double rate_hz = 0;  // achieved: (samples - 1) / seconds
  std::vector<ChannelEnergy> channels;
  std::optional<std::size_t> total_channel;  // index into channels of the whole-board rail
};

// Instantaneous sensors: trapezoid rule between consecutive samples (exact for piecewise
// linear power). Counter sensors: last reading minus first. Times in seconds, any origin.
class EnergyIntegrator {
 public:
  EnergyIntegrator(SensorKind kind, std::size_t channels);

  // Throws edgevln::Error when values has the wrong size, time goes backwards, or a counter
  // decreases (sensors undo wrap-around themselves, so a decrease means a reset).
  void add(double seconds, const std::vector<double>& values);

  std::size_t samples() const { return samples_; }
  double seconds() const { return samples_ == 0 ? 0 : last_t_ - first_t_; }
  std::vector<double> joules() const;
  std::vector<double> peak_watts() const { return peak_; }

 private:
  SensorKind kind_;
  std::size_t channels_;
  std::size_t samples_ = 0;
  double first_t_ = 0;
  double last_t_ = 0;
  std::vector<double> first_;
  std::vector<double> last_;
  std::vector<double> accumulated_;
  std::vector<double> peak_;
};

// Builds a report from an integrator (shared by the sampler and log-file integration).
EnergyReport make_energy_report(const PowerSensor& sensor, const EnergyIntegrator& integrator);
EnergyReport make_energy_report(const std::string& sensor_name, SensorKind kind,
                                const std::vector<std::string>& channels,
                                std::optional<std::size_t> total_channel,
                                const EnergyIntegrator& integrator);

struct PowerSamplerOptions {
  double rate_hz = 200;  // sampling period = 1 / rate_hz; keep >= 100 (docs/telemetry.md)
  // Seconds on any monotonic origin; default steady_clock. Tests inject synthetic time.
  std::function<double()> clock;
};

// Samples `sensor` on its own thread from start() to stop(). The sensor must outlive the
// sampler and must not be read by anyone else meanwhile.
class PowerSampler {
 public:
  explicit PowerSampler(PowerSensor& sensor, PowerSamplerOptions options = {});
  ~PowerSampler();  // stops the thread if still running; never throws
  PowerSampler(const PowerSampler&) = delete;
  PowerSampler& operator=(const PowerSampler&) = delete;

  // Takes the first sample synchronously (so errors surface here), then starts the thread.
  void start();
  // Takes a last sample, joins, and returns the report; rethrows a sensor error from the
  // thread as edgevln::Error.
  EnergyReport stop();
  // Energy so far while running (thread-safe); e.g. difference two snapshots for one phase.
  EnergyReport snapshot() const;
  bool running() const { return running_.load(); }

 private:
  void loop();
  void sample_once();

  PowerSensor& sensor_;
  PowerSamplerOptions options_;
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  EnergyIntegrator integrator_;
  std::thread thread_;
  std::atomic<bool> running_{false};
  bool stop_requested_ = false;
  std::exception_ptr error_;
};

// Samples the board at rest for `seconds` (the caller keeps the workload idle) and returns
// its draw; report it next to a run's energy, never subtract it.
EnergyReport measure_idle(PowerSensor& sensor, double seconds, PowerSamplerOptions options = {});

void to_json(nlohmann::json& j, const ChannelEnergy& channel);
void to_json(nlohmann::json& j, const EnergyReport& report);
// {"run": <report>, "idle": <report or null>, "idle_subtracted": false}
nlohmann::json power_json(const EnergyReport& run, const std::optional<EnergyReport>& idle);

}  // namespace edgevln::telemetry
