// One repeat of one configuration, in the process that loaded it: the recorded frames
// replayed through the driver with phase timers, memory and power telemetry around it.
#pragma once

#include <edgevln/edgevln.h>

#include <cstddef>
#include <string>
#include <vector>

#include "bench/measurement.h"
#include "eval/frame-directory.h"
#include "telemetry/phase-timer.h"
#include "telemetry/sensor-detect.h"

namespace edgevln::bench {

// The driver's per-call timings as a telemetry record. Kind: a model call that began a
// window is kWindowBoundary, another model call kGeneration, else kBuffered. Phases:
// vision, prefill (tap copy included), decode, prune and stop_head from StepTimings; on a
// buffered step `buffered` is what the step spent beyond its timed phases (caching the frame,
// popping the chunk), so its untimed time is 0.
telemetry::StepRecord step_record(const StepResult& step);

struct ReplayOptions {
  std::size_t max_frames = 0;  // replay only the first N frames; 0 = all
  double idle_seconds = 5;     // idle draw sampled before the replay (when a sensor exists)
  double power_rate_hz = 200;  // sampler rate (>= 100, docs/telemetry.md)
  // Waited after each step, as the robot executes the action; the replay's energy includes it.
  double action_period_ms = 0;
  telemetry::DetectOptions sensors;
};

// Decodes the frames first (so PNG decoding is neither timed nor in the energy), measures
// idle, then steps every frame ("step i/n" on stderr) in order (a Stop action does not end the
// replay: every configuration sees the same steps) with the power sampler running. `weights_before`
// is the weight files' residency measured before the model was loaded.
RepeatMeasurement measure_replay(Driver& driver, const eval::FrameDirectory& frames,
                                 std::vector<telemetry::FileResidency> weights_before,
                                 const ReplayOptions& options);

}  // namespace edgevln::bench
