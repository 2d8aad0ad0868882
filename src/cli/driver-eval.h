// Closed-loop evaluation through the driver, as `eval --agent driver` and `demo` run it: the
// evaluation (resumable, eval/evaluator.h), then latency{-shard-i-of-N}.json in the results
// directory (the per-phase step times of the episodes this invocation ran,
// telemetry/phase-stats.h's JSON) and the summary and latency printed. With `write_steps`,
// steps/<episode_id>.jsonl holds each episode's driver steps, one `run --out` line per step
// (decision margins included), written before the episode's result line.
#pragma once

#include <edgevln/edgevln.h>

#include "eval/evaluator.h"

namespace edgevln::cli {

eval::EvalSummary run_driver_eval(eval::EvalOptions options, Driver& driver,
                                  bool write_steps = false);

}  // namespace edgevln::cli
