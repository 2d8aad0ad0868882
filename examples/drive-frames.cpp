// Drives EdgeVLN over a recorded frame directory through the public API alone
// (<edgevln/edgevln.h>, <edgevln/recorded-frames.h>) and prints the action of every step.
//
//   drive-frames VISION.gguf LLM.gguf FRAME_DIR [--stop-head HEAD.gguf] [--max-frames N]
//                [--threads N]
//
// FRAME_DIR is in the format `edgevln record` writes (docs/simulator.md), e.g. the installed
// share/edgevln/bench-episode; its meta.json holds the instruction.
#include <edgevln/edgevln.h>
#include <edgevln/recorded-frames.h>

#include <cstdio>
#include <cstdlib>
#include <exception>
#include <memory>
#include <string>
#include <vector>

namespace {

int usage(const char* program) {
  std::fprintf(stderr,
               "usage: %s VISION.gguf LLM.gguf FRAME_DIR [--stop-head HEAD.gguf] "
               "[--max-frames N] [--threads N]\n",
               program);
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> positional;
  std::string stop_head_path;
  size_t max_frames = 0;  // 0 = all
  int threads = 0;        // 0 = all hardware threads
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    const bool has_value = i + 1 < argc;
    if (arg == "--stop-head" && has_value) {
      stop_head_path = argv[++i];
    } else if (arg == "--max-frames" && has_value) {
      max_frames = std::strtoul(argv[++i], nullptr, 10);
    } else if (arg == "--threads" && has_value) {
      threads = std::atoi(argv[++i]);
    } else if (!arg.empty() && arg[0] == '-') {
      return usage(argv[0]);
    } else {
      positional.push_back(arg);
    }
  }
  if (positional.size() != 3) return usage(argv[0]);

  try {
    const auto frames = edgevln::RecordedFrames::open(positional[2]);
    if (frames->instruction().empty()) throw edgevln::Error(positional[2] + ": no instruction");

    edgevln::RuntimeOptions runtime;
    runtime.threads = threads;
    std::unique_ptr<edgevln::StopHead> stop_head;
    edgevln::LanguageModel::Options llm_options;
    if (!stop_head_path.empty()) {
      stop_head = edgevln::StopHead::load(stop_head_path);
      // The head reads the LLM's hidden state at its layer: the LLM must tap it.
      if (stop_head->tap_layer() >= 1) llm_options.tap_layers = {stop_head->tap_layer()};
    }
    const auto vision = edgevln::VisionEncoder::load(positional[0], runtime);
    const auto llm = edgevln::LanguageModel::load(positional[1], llm_options, runtime);
    if (stop_head) stop_head->check_backbone(*vision, *llm);

    // The decoding the LLM was trained with (its edgevln.driver.* keys: for the shipped model
    // StreamVLN's answer grammar, four actions a model call), as `edgevln run` uses it.
    const edgevln::DriverOptions options = edgevln::trained_driver_options(positional[1]);
    const auto driver = edgevln::Driver::create(*vision, *llm, options, stop_head.get());

    driver->reset(frames->instruction());
    std::printf("instruction: %s\n", frames->instruction().c_str());
    const size_t steps =
        max_frames == 0 || max_frames > frames->size() ? frames->size() : max_frames;
    for (size_t i = 0; i < steps; ++i) {
      const edgevln::StepResult step = driver->step(frames->load(i));
      std::printf("step %3d: %-7s", step.step, edgevln::action_name(step.action));
      if (step.generated) {
        std::printf("  model call (%.1f ms):", step.timings.total_ms);
        for (const edgevln::Action a : step.chunk) std::printf(" %s", edgevln::action_name(a));
        if (step.stop_head_fired) std::printf("  [stop head fired]");
      }
      std::printf("\n");
      if (step.action == edgevln::Action::Stop) break;
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
}
