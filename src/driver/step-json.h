// The driver as JSON: one step (docs/driver.md, "Replay"), which `run` writes as lines and
// `serve` replies with (docs/serving.md), and its settings.
#pragma once

#include <edgevln/edgevln.h>

#include <nlohmann/json.hpp>

namespace edgevln::driver {

nlohmann::json step_json(const StepResult& step);
// Every driver setting that changes what the driver computes (records of runs that resume).
nlohmann::json driver_options_json(const DriverOptions& options);

}  // namespace edgevln::driver
