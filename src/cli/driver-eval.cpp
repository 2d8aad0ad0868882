#include "cli/driver-eval.h"

#include <cstdio>
#include <nlohmann/json.hpp>

#include "bench/measurement.h"
#include "bench/replay.h"
#include "common/atomic-file.h"
#include "driver/step-json.h"
#include "eval/driver-agent.h"
#include "telemetry/phase-stats.h"

namespace edgevln::cli {
namespace {

void print_latency(const telemetry::LatencySummary& s) {
  using telemetry::Phase;
  const auto ms = [](const telemetry::Stats& x) { return x.mean * 1e3; };
  const auto& a = s.all;
  std::printf(
      "latency per step (mean over %zu steps, ms): total %.2f | vision %.2f  prefill %.2f  decode "
      "%.2f  prune %.2f  stop head %.3f\n",
      a.steps, ms(a.total), ms(a.phases[static_cast<size_t>(Phase::kVision)]),
      ms(a.phases[static_cast<size_t>(Phase::kPrefill)]),
      ms(a.phases[static_cast<size_t>(Phase::kDecode)]),
      ms(a.phases[static_cast<size_t>(Phase::kPrune)]),
      ms(a.phases[static_cast<size_t>(Phase::kStopHead)]));
  std::printf("per model call (%zu calls, ms): mean %.2f, p90 %.2f; window starts: mean %.2f\n",
              s.generation.steps, ms(s.generation.total), s.generation.total.p90 * 1e3,
              ms(s.window_boundary.total));
}

}  // namespace

eval::EvalSummary run_driver_eval(eval::EvalOptions options, Driver& driver, bool write_steps) {
  telemetry::PhaseAggregator latency;
  std::string step_lines;
  if (write_steps) {
    options.episode_finished = [&step_lines, &options](const eval::Episode& episode) {
      make_directories(options.out_dir + "/steps");
      write_file_atomic(options.out_dir + "/steps/" + std::to_string(episode.episode_id) + ".jsonl",
                        step_lines);
      step_lines.clear();
    };
  }
  const eval::EvalSummary summary = eval::run_eval(
      options, eval::driver_agent_factory(driver, [&](const eval::Episode&, const StepResult& s) {
        latency.add(bench::step_record(s));
        if (write_steps) step_lines += driver::step_json(s).dump() + "\n";
      }));
  eval::print_summary_table(stdout, summary);
  if (!latency.records().empty()) {
    const telemetry::LatencySummary s = latency.summary();
    const nlohmann::json file = {{"format", "edgevln-latency-v1"},
                                 {"latency", bench::latency_json(bench::category_means(s))}};
    write_file_atomic(options.out_dir + "/latency" +
                          eval::shard_suffix(options.shard_index, options.shard_count) + ".json",
                      file.dump(2) + "\n");
    print_latency(s);
  }
  return summary;
}

}  // namespace edgevln::cli
