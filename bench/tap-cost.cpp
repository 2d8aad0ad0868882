// Cost of the hidden-state tap: the same StreamVLN first turn prefilled with and without a
// tap layer, alternating, on one LLM GGUF.
#include <edgevln/edgevln.h>

#include <cstdio>
#include <cstdlib>

#include "driver/streamvln-prompt.h"

int main(int argc, char** argv) {
  if (argc < 4) {
    std::fprintf(stderr, "usage: %s LLM.gguf TAP_LAYER REPEATS [THREADS]\n", argv[0]);
    return 2;
  }
  try {
    edgevln::RuntimeOptions runtime;
    runtime.threads = argc > 4 ? std::atoi(argv[4]) : 0;
    edgevln::LanguageModel::Options plain, tapped;
    tapped.tap_layers = {std::atoi(argv[2])};
    auto a = edgevln::LanguageModel::load(argv[1], plain, runtime);
    auto b = edgevln::LanguageModel::load(argv[1], tapped, runtime);
    const int dim = a->embedding_dim(), tokens = 196;
    std::vector<float> frame(static_cast<size_t>(tokens) * dim);
    for (size_t i = 0; i < frame.size(); ++i) frame[i] = 0.01f * static_cast<float>(i % 97) - 0.4f;
    const int repeats = std::atoi(argv[3]);
    double ms_plain = 0, ms_tapped = 0;
    int positions = 0;
    for (int r = 0; r <= repeats; ++r) {  // r == 0 warms both up
      a->truncate(0);
      b->truncate(0);
      const auto pa =
          a->append(edgevln::driver::first_turn("Go to the kitchen.", {}, frame, false));
      const auto pb = b->append(edgevln::driver::first_turn("Go to the kitchen.", {}, frame, true));
      if (r == 0) continue;
      ms_plain += pa.ms;
      ms_tapped += pb.ms;
      positions = pa.tokens;
    }
    std::printf(
        "%s: prefill of %d positions (196 image rows): %.2f ms without tap, %.2f ms with "
        "tap of hidden_states[%s] (%+.2f ms, %+.1f %%), %d repeats\n",
        argv[1], positions, ms_plain / repeats, ms_tapped / repeats, argv[2],
        (ms_tapped - ms_plain) / repeats, 100.0 * (ms_tapped - ms_plain) / ms_plain, repeats);
  } catch (const edgevln::Error& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
  return 0;
}
