// The stop heads' cost per decision (FP32 on the CPU, one thread), each kind at a backbone's
// widths, with seeded weights: the same work a trained head does. Not a test.
//
//   bench-stop-head-cost [LLM_WIDTH TOWER_WIDTH [DECISIONS]]   (default: StreamVLN-8B, 3584 1152,
//   125)
//
// A decision of LATTE costs more the more decisions its buffer holds, so each episode ranks
// DECISIONS decisions (125: a 500-step episode at 4 actions a call) and the mean over all of
// them is reported, with the last decision's time apart.
#include <edgevln/edgevln.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "common/splitmix64.h"
#include "stop/head-file.h"

int main(int argc, char** argv) {
  using namespace edgevln;
  const int llm = argc > 2 ? std::atoi(argv[1]) : 3584;
  const int tower = argc > 2 ? std::atoi(argv[2]) : 1152;
  const int decisions = argc > 3 ? std::atoi(argv[3]) : 125;
  if (llm < 1 || tower < 1 || decisions < 1) {
    std::fprintf(stderr, "usage: %s [LLM_WIDTH TOWER_WIDTH [DECISIONS]]\n", argv[0]);
    return 2;
  }
  std::vector<float> hidden(static_cast<size_t>(llm)), vision(static_cast<size_t>(tower)),
      instruction(static_cast<size_t>(llm));
  uint64_t state = 1;
  for (auto* v : {&hidden, &vision, &instruction})
    for (float& x : *v) x = static_cast<float>(splitmix64(&state) >> 40) / 16777216.0f - 0.5f;
  std::printf("widths: LLM %d, tower %d; %d decisions per episode\n", llm, tower, decisions);
  std::printf("%-12s %10s %14s %14s\n", "kind", "MB", "ms/decision", "last ms");
  for (auto kind : {stop::HeadKind::MlpVision, stop::HeadKind::MlpConcat, stop::HeadKind::MlpFilm,
                    stop::HeadKind::MlpHidden, stop::HeadKind::Latte}) {
    const stop::HeadConfig c = stop::default_head_config(kind, llm, tower, 1);
    const std::string path =
        "/tmp/edgevln-stop-head-cost-" + std::string(stop::kind_name(kind)) + ".gguf";
    stop::write_head_file(path, {c, stop::initial_weights(c, 0)});
    const auto head = StopHead::load(path);
    std::remove(path.c_str());
    StopHeadInputs in{hidden.data(), vision.data(), instruction.data()};
    double total = 0, last = 0;
    const int episodes = 3;
    for (int e = 0; e < episodes; ++e) {
      auto episode = head->begin_episode();
      for (int k = 0; k < decisions; ++k) {
        const auto start = std::chrono::steady_clock::now();
        volatile float r = episode->rank(in);
        (void)r;
        const double ms =
            std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
                .count();
        total += ms;
        if (k == decisions - 1) last = ms;
      }
    }
    std::printf("%-12s %10.2f %14.4f %14.4f\n", stop::kind_name(kind),
                static_cast<double>(stop::trainable_parameter_count(c)) * 4 / 1e6,
                total / (episodes * decisions), last);
  }
  return 0;
}
