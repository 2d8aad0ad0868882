// The driver's two strategies side by side on the same backbone and the same recorded frames:
// amortized step time, decode steps and prefill tokens per generation, frame cache memory,
// tap cost and pruning ratio.
// Usage: bench-driver-strategies LLM VISION FRAMES_DIR [TAP_LAYER [REPEATS [exact]]]
// (`exact`: F32 KV cache without flash attention, LanguageModel::Options::exact_attention)
// The repeats alternate faithful and fast, so that both see the same machine load; each
// strategy's median repeat is reported.
#include <edgevln/edgevln.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "eval/frame-directory.h"

namespace {

struct Totals {
  double step_ms = 0, vision_ms = 0, prefill_ms = 0, decode_ms = 0, prune_ms = 0, tap_ms = 0;
  int steps = 0, generations = 0, decode_steps = 0, prefill_tokens = 0, encodings = 0;
  long tokens_in = 0, tokens_kept = 0;
  size_t peak_cache = 0;
  std::vector<edgevln::Action> actions;
  std::vector<float> margins;  // per step: the call's decision margin (inf without a call)
};

Totals replay(edgevln::Driver& driver, const edgevln::eval::FrameDirectory& frames,
              const std::vector<edgevln::Observation>& observations) {
  Totals t;
  driver.reset(frames.instruction());
  for (const auto& o : observations) {
    const auto r = driver.step(o);
    t.actions.push_back(r.action);
    t.margins.push_back(r.decision_margin);
    ++t.steps;
    t.step_ms += r.timings.total_ms;
    t.vision_ms += r.timings.vision_ms;
    t.prefill_ms += r.timings.prefill_ms;
    t.decode_ms += r.timings.decode_ms;
    t.prune_ms += r.timings.prune_ms;
    t.tap_ms += r.timings.tap_ms;
    t.generations += r.generated;
    t.decode_steps += r.decode_steps;
    t.encodings += r.frames_encoded;
    t.prefill_tokens += r.prefill_tokens;
    t.tokens_in += r.prune.tokens_in;
    t.tokens_kept += r.prune.tokens_kept;
    const auto m = driver.memory();
    t.peak_cache = std::max(t.peak_cache, m.cached_embedding_bytes + m.cached_image_bytes);
  }
  return t;
}

void print(const char* name, const Totals& t) {
  std::printf(
      "%-9s %6.1f ms/step  vision %6.1f  prefill %6.1f  decode %6.1f  prune %5.2f  tap %5.2f"
      "  | %2d gen, %d encodings, %.2f decode steps/gen, %.1f prefill tokens/gen, cache %.1f MB, "
      "pruned %.1f %%\n",
      name, t.step_ms / t.steps, t.vision_ms / t.steps, t.prefill_ms / t.steps,
      t.decode_ms / t.steps, t.prune_ms / t.steps, t.tap_ms / t.steps, t.generations, t.encodings,
      static_cast<double>(t.decode_steps) / t.generations,
      static_cast<double>(t.prefill_tokens) / t.generations,
      static_cast<double>(t.peak_cache) / 1e6,
      t.tokens_in ? 100.0 * static_cast<double>(t.tokens_in - t.tokens_kept) /
                        static_cast<double>(t.tokens_in)
                  : 0.0);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 4) {
    std::fprintf(stderr,
                 "usage: %s LLM.gguf VISION.gguf FRAMES_DIR [TAP_LAYER [REPEATS [exact]]]\n",
                 argv[0]);
    return 2;
  }
  try {
    const edgevln::eval::FrameDirectory frames(argv[3]);
    std::vector<edgevln::Observation> observations;
    for (size_t i = 0; i < frames.size(); ++i) observations.push_back(frames.load(i));
    edgevln::LanguageModel::Options llm_options;
    if (argc > 4 && std::atoi(argv[4]) != -1) llm_options.tap_layers = {std::atoi(argv[4])};
    const int repeats = std::max(1, argc > 5 ? std::atoi(argv[5]) : 1);
    llm_options.exact_attention = argc > 6 && std::string(argv[6]) == "exact";
    auto llm = edgevln::LanguageModel::load(argv[1], llm_options);
    auto vision = edgevln::VisionEncoder::load(argv[2]);
    edgevln::DriverOptions options;
    // Random weights answer what a trained StreamVLN answers: chunks of exactly 4 actions.
    options.constrain_to_actions = true;
    options.min_chunk_actions = options.max_chunk_actions = 4;
    options.strategy = edgevln::DriverOptions::Strategy::Faithful;
    auto faithful_driver = edgevln::Driver::create(*vision, *llm, options);
    options.strategy = edgevln::DriverOptions::Strategy::Fast;
    auto fast_driver = edgevln::Driver::create(*vision, *llm, options);
    std::printf("%s + %s, %zu frames from %s, %d repeats%s\n", argv[1], argv[2], frames.size(),
                argv[3], repeats, llm_options.exact_attention ? ", exact attention" : "");
    std::vector<Totals> faithful_runs, fast_runs;
    for (int r = 0; r < repeats; ++r) {
      faithful_runs.push_back(replay(*faithful_driver, frames, observations));
      fast_runs.push_back(replay(*fast_driver, frames, observations));
    }
    auto median = [](std::vector<Totals> runs) {
      std::sort(runs.begin(), runs.end(),
                [](const Totals& a, const Totals& b) { return a.step_ms < b.step_ms; });
      return runs[runs.size() / 2];
    };
    const Totals faithful = median(faithful_runs), fast = median(fast_runs);
    bool same = true;
    for (const auto& run : faithful_runs) same = same && run.actions == faithful.actions;
    for (const auto& run : fast_runs) same = same && run.actions == faithful.actions;
    print("faithful", faithful);
    print("fast", fast);
    // Where the actions part, show how close the greedy decision was: rounding flips near-ties.
    for (size_t i = 0; i < fast.actions.size() && i < faithful.actions.size(); ++i) {
      if (fast.actions[i] == faithful.actions[i]) continue;
      size_t call = i;
      while (call > 0 && !std::isfinite(faithful.margins[call])) --call;
      std::printf(
          "actions part at step %zu (call at step %zu): decision margin %.3g faithful, "
          "%.3g fast\n",
          i, call, faithful.margins[call], fast.margins[call]);
      break;
    }
    std::printf("fast/faithful amortized step time (medians): %.3f; same actions: %s\n",
                fast.step_ms / faithful.step_ms, same ? "yes" : "NO");
    return same ? 0 : 1;
  } catch (const edgevln::Error& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
}
