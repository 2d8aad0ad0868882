// One driver step as JSON (docs/driver.md, "Replay"): `run` writes these as lines and
// `serve` replies with them (docs/serving.md).
#pragma once

#include <edgevln/edgevln.h>

#include <nlohmann/json.hpp>

namespace edgevln {

nlohmann::json step_json(const StepResult& step);

}  // namespace edgevln
