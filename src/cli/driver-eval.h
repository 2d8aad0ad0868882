// Closed-loop evaluation through the driver, as `eval --agent driver` and `demo` run it: the
// evaluation (resumable, eval/evaluator.h), then latency{-shard-i-of-N}.json in the results
// directory (the per-phase step times of the episodes this invocation ran,
// telemetry/phase-stats.h's JSON) and the summary and latency printed.
#pragma once

#include <edgevln/edgevln.h>

#include "eval/evaluator.h"

namespace edgevln::cli {

eval::EvalSummary run_driver_eval(const eval::EvalOptions& options, Driver& driver);

}  // namespace edgevln::cli
