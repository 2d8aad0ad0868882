#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <fstream>

#include "cli/commands.h"
#include "cli/model-options.h"
#include "common/atomic-file.h"
#include "driver/step-json.h"
#include "eval/frame-directory.h"
#include "telemetry/phase-stats.h"

namespace edgevln::cli {

void add_run_command(CLI::App& app) {
  auto* cmd = app.add_subcommand("run", "Replay a recorded frame directory through the driver");
  auto args = std::make_shared<ModelArgs>();
  auto frames = std::make_shared<std::string>();
  auto instruction = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>();
  add_model_options(cmd, *args, true);
  cmd->add_option("--frames", *frames, "frame directory (docs/simulator.md)")->required();
  cmd->add_option("--instruction", *instruction,
                  "instruction (default: the directory's meta.json)");
  cmd->add_option("--out", *out, "write one JSON line per step here");
  cmd->callback([args, frames, instruction, out] {
    eval::FrameDirectory directory(*frames);
    const std::string text = instruction->empty() ? directory.instruction() : *instruction;
    if (text.empty()) throw Error(*frames + ": meta.json has no instruction: pass --instruction");
    auto backbone = load_backbone(*args);
    std::fprintf(stderr, "answer decoding: %s\nstop head: %s\n",
                 decoding_summary(backbone.driver->options()).c_str(),
                 stop_head_summary(backbone.stop_head.get(), backbone.driver->options()).c_str());
    backbone.driver->reset(text);
    std::string lines;
    double total_ms = 0;
    int steps = 0, generations = 0, decode_steps = 0, redone = 0;
    std::vector<double> window_start_ms, within_window_ms;  // time to action per call
    for (size_t i = 0; i < directory.size(); ++i) {
      const auto step = backbone.driver->step(directory.load(i));
      lines += driver::step_json(step).dump() + "\n";
      total_ms += step.timings.total_ms;
      ++steps;
      generations += step.generated;
      decode_steps += step.decode_steps;
      redone += step.redone;
      if (step.generated)
        (step.window_start ? window_start_ms : within_window_ms).push_back(step.timings.total_ms);
      if (isatty(fileno(stderr)) || (i + 1) % 25 == 0)
        std::fprintf(stderr, "%sstep %zu/%zu  %s%s", isatty(fileno(stderr)) ? "\r" : "", i + 1,
                     directory.size(), action_name(step.action),
                     isatty(fileno(stderr)) ? "" : "\n");
      if (step.stop_head_fired)
        std::fprintf(stderr, "\nthe stop head's trigger fired at step %d (rank %.3f)", step.step,
                     static_cast<double>(step.stop_rank));
      if (step.action == Action::Stop) break;
    }
    std::fprintf(stderr, "\n");
    if (!out->empty()) write_file_atomic(*out, lines);
    const auto memory = backbone.driver->memory();
    std::printf(
        "%d generations, %.1f ms per step amortized, %.2f decode steps per generation, "
        "frame cache %zu frames (%zu B embeddings, %zu B images)\n",
        generations, total_ms / std::max(1, steps),
        generations ? static_cast<double>(decode_steps) / generations : 0.0, memory.frames,
        memory.cached_embedding_bytes, memory.cached_image_bytes);
    std::printf(
        "time to action p50/p95/max: window starts %s, within windows %s; %d of %d "
        "calls redone the faithful way\n",
        telemetry::latency_summary(window_start_ms).c_str(),
        telemetry::latency_summary(within_window_ms).c_str(), redone, generations);
  });
}

}  // namespace edgevln::cli
