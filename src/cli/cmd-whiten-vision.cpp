// `edgevln whiten-vision`: the projector whitening fitted on the training houses' frames
// (src/train/vision-whitening.h).
#include <cstdio>

#include "cli/commands.h"
#include "train/vision-whitening.h"

namespace edgevln::cli {

void add_whiten_vision_command(CLI::App& app) {
  auto o = std::make_shared<train::VisionWhiteningOptions>();
  auto* cmd = app.add_subcommand(
      "whiten-vision",
      "Rewrite a vision GGUF's last projector layer so that its tokens are whitened on frames "
      "of the episodes' houses");
  cmd->add_option("--vision", o->vision_path, "vision GGUF to whiten")->required();
  cmd->add_option("--episodes", o->episodes_path, "episodes whose houses give the frames")
      ->required();
  cmd->add_option("--poses-per-house", o->poses_per_house, "random free poses rendered per house")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--target-rms", o->target_rms, "RMS per coordinate of the whitened tokens")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--seed", o->seed, "seed of the poses")->capture_default_str();
  cmd->add_option("--threads", o->threads, "CPU threads")->capture_default_str();
  cmd->add_option("--width", o->camera.width, "camera width in pixels")->capture_default_str();
  cmd->add_option("--height", o->camera.height, "camera height in pixels")->capture_default_str();
  cmd->add_option("--out", o->out_path, "whitened vision GGUF")->required();
  cmd->callback([o] {
    const auto w = train::whiten_vision(*o);
    std::printf("%s: whitened over %d of %d directions, spread %.6g per direction\n",
                o->out_path.c_str(), w.directions, w.dim, w.scale);
  });
}

}  // namespace edgevln::cli
