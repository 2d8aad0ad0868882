// The driver's three strategies side by side on the same backbone and the same recorded frames:
// time to action per model call (the wall time from the frame handed to the driver to the
// action returned: p50 / p95 / max, window starts apart from the calls within a window), the
// compute per step (background work included), decode steps and prefill tokens per generation,
// redone calls, frame cache memory and pruning ratio.
//
// Usage: bench-driver-strategies LLM VISION FRAMES_DIR [TAP_LAYER [REPEATS [exact]]]
//          [--action-period-ms MS] [--redo-margin X] [--strategies LIST] [--calls CSV]
// `exact`: F32 KV cache without flash attention (LanguageModel::Options::exact_attention).
// --action-period-ms: how long the robot takes to execute one action; the replay waits that
// long after each step, and the pipelined strategy works meanwhile (default 500: a legged
// robot walking 25 cm at 0.5 m/s or turning 15 degrees at 30 degrees/s; docs/driver.md).
// --redo-margin: DriverOptions::redo_margin (default: calibrated). --strategies: a comma list
// of faithful, fast, pipelined (default all three). --calls: one CSV row per model call of each
// strategy's median repeat (its time to action and where it went). The repeats alternate the
// strategies, so that all see the same machine load; each strategy's median repeat is reported.
// Exit 1 when a strategy's actions differ from the first one's.
#include <edgevln/edgevln.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <thread>

#include "eval/frame-directory.h"
#include "telemetry/phase-stats.h"

namespace {

struct Totals {
  double step_ms = 0, compute_ms = 0, vision_ms = 0, prefill_ms = 0, decode_ms = 0, redo_ms = 0,
         wait_ms = 0, background_ms = 0;
  int steps = 0, generations = 0, decode_steps = 0, prefill_tokens = 0, encodings = 0, redone = 0;
  long tokens_in = 0, tokens_kept = 0;
  size_t peak_driver_memory = 0;
  std::vector<double> window_start_ms, within_window_ms;  // time to action per call
  std::vector<double> calls() const {
    std::vector<double> all = window_start_ms;
    all.insert(all.end(), within_window_ms.begin(), within_window_ms.end());
    return all;
  }
  std::vector<edgevln::Action> actions;
  std::vector<float> margins;  // per step: the call's decision margin (inf without a call)
  std::vector<edgevln::StepResult> call_results;  // without features
};

Totals replay(edgevln::Driver& driver, const edgevln::eval::FrameDirectory& frames,
              const std::vector<edgevln::Observation>& observations,
              std::chrono::milliseconds action_period) {
  Totals t;
  driver.reset(frames.instruction());
  for (const auto& o : observations) {
    const auto r = driver.step(o);
    const auto& ms = r.timings;
    t.actions.push_back(r.action);
    t.margins.push_back(r.decision_margin);
    ++t.steps;
    t.step_ms += ms.total_ms;
    t.compute_ms += ms.total_ms - ms.wait_ms + ms.background_ms;
    t.vision_ms += ms.vision_ms;
    t.prefill_ms += ms.prefill_ms;
    t.decode_ms += ms.decode_ms;
    t.redo_ms += ms.redo_ms;
    t.wait_ms += ms.wait_ms;
    t.background_ms += ms.background_ms;
    t.generations += r.generated;
    t.redone += r.redone;
    t.decode_steps += r.decode_steps;
    t.encodings += r.frames_encoded;
    t.prefill_tokens += r.prefill_tokens;
    t.tokens_in += r.prune.tokens_in;
    t.tokens_kept += r.prune.tokens_kept;
    if (r.generated) {
      (r.window_start ? t.window_start_ms : t.within_window_ms).push_back(ms.total_ms);
      t.call_results.push_back(r);
      t.call_results.back().features.clear();
    }
    const auto m = driver.memory();
    t.peak_driver_memory =
        std::max(t.peak_driver_memory, m.cached_embedding_bytes + m.cached_image_bytes +
                                           m.redo_log_bytes + m.prefix_rows_bytes);
    std::this_thread::sleep_for(action_period);  // the robot executes the action
  }
  driver.pause_background();  // a job for a window the replay never reaches is not waited for
  driver.resume_background();
  return t;
}

void print(const std::string& name, const Totals& t) {
  std::printf(
      "%-9s time to action p50/p95/max ms: all calls %s | window starts %s | within windows %s\n"
      "%-9s compute %.1f ms/step (foreground %.1f, background %.1f, waited %.1f, redo %.1f) "
      "vision %.1f prefill %.1f decode %.1f | %d gen, %d redone, %d encodings, %.2f decode "
      "steps/gen, %.1f prefill tokens/gen, driver memory %.1f MB, pruned %.1f %%\n",
      name.c_str(), edgevln::telemetry::latency_summary(t.calls()).c_str(),
      edgevln::telemetry::latency_summary(t.window_start_ms).c_str(),
      edgevln::telemetry::latency_summary(t.within_window_ms).c_str(), "", t.compute_ms / t.steps,
      t.step_ms / t.steps, t.background_ms / t.steps, t.wait_ms / t.steps, t.redo_ms / t.steps,
      t.vision_ms / t.steps, t.prefill_ms / t.steps, t.decode_ms / t.steps, t.generations, t.redone,
      t.encodings, static_cast<double>(t.decode_steps) / t.generations,
      static_cast<double>(t.prefill_tokens) / t.generations,
      static_cast<double>(t.peak_driver_memory) / 1e6,
      t.tokens_in ? 100.0 * static_cast<double>(t.tokens_in - t.tokens_kept) /
                        static_cast<double>(t.tokens_in)
                  : 0.0);
}

void write_calls(const std::string& path, const std::vector<std::string>& names,
                 const std::vector<Totals>& medians) {
  FILE* out = std::fopen(path.c_str(), "w");
  if (!out) throw edgevln::Error(path + ": cannot write");
  std::fprintf(out,
               "strategy,step,window_start,time_to_action_ms,wait_ms,vision_ms,prefill_ms,"
               "decode_ms,redo_ms,prefill_tokens,redone\n");
  for (size_t s = 0; s < names.size(); ++s)
    for (const auto& r : medians[s].call_results)
      std::fprintf(out, "%s,%d,%d,%.1f,%.1f,%.1f,%.1f,%.1f,%.1f,%d,%d\n", names[s].c_str(), r.step,
                   r.window_start ? 1 : 0, r.timings.total_ms, r.timings.wait_ms,
                   r.timings.vision_ms, r.timings.prefill_ms, r.timings.decode_ms,
                   r.timings.redo_ms, r.prefill_tokens, r.redone ? 1 : 0);
  if (std::fclose(out) != 0) throw edgevln::Error(path + ": cannot write");
}

double p95_of_calls(const Totals& t) {
  return edgevln::telemetry::percentile(t.calls(), 0.95);
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> positional;
  int action_period_ms = 500;
  float redo_margin = -1.0f;
  std::string strategy_list = "faithful,fast,pipelined";
  std::string calls_path;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if ((arg == "--action-period-ms" || arg == "--redo-margin" || arg == "--strategies" ||
         arg == "--calls") &&
        i + 1 < argc) {
      const std::string value = argv[++i];
      if (arg == "--action-period-ms") action_period_ms = std::atoi(value.c_str());
      if (arg == "--redo-margin") redo_margin = std::strtof(value.c_str(), nullptr);
      if (arg == "--strategies") strategy_list = value;
      if (arg == "--calls") calls_path = value;
    } else {
      positional.push_back(arg);
    }
  }
  if (positional.size() < 3 || action_period_ms < 0) {
    std::fprintf(stderr,
                 "usage: %s LLM.gguf VISION.gguf FRAMES_DIR [TAP_LAYER [REPEATS [exact]]] "
                 "[--action-period-ms MS] [--redo-margin X] [--strategies LIST] [--calls CSV]\n",
                 argv[0]);
    return 2;
  }
  try {
    const edgevln::eval::FrameDirectory frames(positional[2]);
    std::vector<edgevln::Observation> observations;
    for (size_t i = 0; i < frames.size(); ++i) observations.push_back(frames.load(i));
    edgevln::LanguageModel::Options llm_options;
    if (positional.size() > 3 && std::atoi(positional[3].c_str()) != -1)
      llm_options.tap_layers = {std::atoi(positional[3].c_str())};
    const int repeats = std::max(1, positional.size() > 4 ? std::atoi(positional[4].c_str()) : 1);
    llm_options.exact_attention = positional.size() > 5 && positional[5] == "exact";
    // The pipelined strategy's second sequence; the others use the first alone, and a
    // sequence computes what a one-sequence model computes.
    if (strategy_list.find("pipelined") != std::string::npos) llm_options.sequences = 2;
    auto llm = edgevln::LanguageModel::load(positional[0], llm_options);
    auto vision = edgevln::VisionEncoder::load(positional[1]);
    edgevln::DriverOptions options;
    // Random weights answer what a trained StreamVLN answers: chunks of exactly 4 actions.
    options.constrain_to_actions = true;
    options.min_chunk_actions = options.max_chunk_actions = 4;
    options.redo_margin = redo_margin;
    std::vector<std::string> names;
    std::vector<std::unique_ptr<edgevln::Driver>> drivers;
    for (size_t start = 0; start <= strategy_list.size();) {
      const size_t comma = std::min(strategy_list.find(',', start), strategy_list.size());
      names.push_back(strategy_list.substr(start, comma - start));
      options.strategy = edgevln::strategy_from_name(names.back());
      drivers.push_back(edgevln::Driver::create(*vision, *llm, options));
      start = comma + 1;
    }
    std::printf("%s + %s, %zu frames from %s, %d repeats%s, action period %d ms\n",
                positional[0].c_str(), positional[1].c_str(), frames.size(), positional[2].c_str(),
                repeats, llm_options.exact_attention ? ", exact attention" : "", action_period_ms);
    for (size_t s = 0; s < drivers.size(); ++s)
      if (names[s] != "faithful")
        std::printf("%s: redo margin %.4g\n", names[s].c_str(),
                    static_cast<double>(drivers[s]->options().redo_margin));
    std::vector<std::vector<Totals>> runs(drivers.size());
    for (int r = 0; r < repeats; ++r)
      for (size_t s = 0; s < drivers.size(); ++s)
        runs[s].push_back(
            replay(*drivers[s], frames, observations, std::chrono::milliseconds(action_period_ms)));
    auto median = [](std::vector<Totals> of) {
      std::sort(of.begin(), of.end(),
                [](const Totals& a, const Totals& b) { return a.step_ms < b.step_ms; });
      return of[of.size() / 2];
    };
    const auto& reference = runs[0][0];
    bool same = true;
    std::vector<Totals> medians;
    for (size_t s = 0; s < drivers.size(); ++s) {
      for (const auto& run : runs[s]) same = same && run.actions == reference.actions;
      medians.push_back(median(runs[s]));
      print(names[s], medians.back());
      // Where the actions part, show how close the greedy decision was.
      const Totals& t = medians.back();
      for (size_t i = 0; i < t.actions.size() && i < reference.actions.size(); ++i) {
        if (t.actions[i] == reference.actions[i]) continue;
        size_t call = i;
        while (call > 0 && !std::isfinite(reference.margins[call])) --call;
        std::printf(
            "  actions part from %s's at step %zu (call at step %zu): decision margin "
            "%.3g there, %.3g here\n",
            names[0].c_str(), i, call, static_cast<double>(reference.margins[call]),
            static_cast<double>(t.margins[call]));
        break;
      }
    }
    for (size_t s = 1; s < drivers.size(); ++s)
      std::printf(
          "%s/%s (medians): amortized step time %.3f, compute per step %.3f, p95 time "
          "to action %.3f\n",
          names[s].c_str(), names[0].c_str(), medians[s].step_ms / medians[0].step_ms,
          medians[s].compute_ms / medians[0].compute_ms,
          p95_of_calls(medians[s]) / p95_of_calls(medians[0]));
    for (size_t s = 0; s < drivers.size(); ++s) {
      const auto& t = medians[s];
      if (t.window_start_ms.empty() || t.within_window_ms.empty()) continue;
      std::printf("%s: median window-start / median within-window time to action %.3f\n",
                  names[s].c_str(),
                  edgevln::telemetry::percentile(t.window_start_ms, 0.5) /
                      edgevln::telemetry::percentile(t.within_window_ms, 0.5));
    }
    if (!calls_path.empty()) write_calls(calls_path, names, medians);
    std::printf("same actions: %s\n", same ? "yes" : "NO");
    return same ? 0 : 1;
  } catch (const edgevln::Error& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
}
