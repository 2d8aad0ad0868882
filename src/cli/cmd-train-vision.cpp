// `edgevln train-vision`: a vision file's tower and projector trained on the renderer's labels,
// or a linear probe of what its rows hold (src/train/vision-trainer.h).
#include <cstdio>

#include "cli/commands.h"
#include "train/reference-model.h"
#include "train/vision-trainer.h"

namespace edgevln::cli {

void add_train_vision_command(CLI::App& app) {
  auto o = std::make_shared<train::VisionTrainOptions>();
  o->camera = train::reference_camera();
  auto* cmd = app.add_subcommand(
      "train-vision",
      "Train a vision GGUF's tower and projector to read the simulator's labels (surface class, "
      "room, colour, depth per token; the room the camera is in) from frames of the episodes' "
      "houses; --train heads only fits linear heads: a probe of the file as it is");
  cmd->add_option("--init", o->init_path, "vision GGUF to start from")->required();
  cmd->add_option("--episodes", o->episodes_path, "episodes whose houses give the training frames")
      ->required();
  cmd->add_option("--val", o->val_path, "episodes whose houses give the held-out frames")
      ->required();
  cmd->add_option("--train", o->train, "what is trained: all | projector | heads")
      ->capture_default_str();
  cmd->add_option("--steps", o->steps, "optimizer steps")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--batch", o->batch, "frames per step")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--lr", o->optimizer.learning_rate, "peak learning rate (AdamW)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--weight-decay", o->optimizer.weight_decay, "AdamW weight decay on matrices")
      ->capture_default_str();
  cmd->add_option("--warmup-steps", o->warmup_steps,
                  "linear warm-up steps before the half-cosine decay")
      ->capture_default_str();
  cmd->add_option("--val-poses", o->val_poses, "held-out poses per --val house")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--eval-every", o->eval_every, "steps between held-out evaluations")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--checkpoint-every", o->checkpoint_every, "steps between checkpoints")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--width", o->camera.width, "camera width in pixels")->capture_default_str();
  cmd->add_option("--height", o->camera.height, "camera height in pixels")->capture_default_str();
  cmd->add_option("--seed", o->seed, "seed of the frames and the heads")->capture_default_str();
  cmd->add_option("--threads", o->threads, "CPU threads")->capture_default_str();
  cmd->add_option("--out", o->out_dir, "output directory (resumed when it holds a checkpoint)")
      ->required();
  cmd->callback([o] {
    const auto report = train::train_vision(*o);
    std::printf("train-vision: %lld steps (%.0f s in this run); held-out loss %.4f\n",
                static_cast<long long>(report.steps), report.seconds, report.last.loss);
    std::printf("  %-8s %9s %9s %9s\n", "group", "loss", "accuracy", "majority");
    for (const auto& s : report.last.groups)
      std::printf("  %-8s %9.4f %8.2f%% %8.2f%%\n", s.group.c_str(), s.loss, 100 * s.accuracy,
                  100 * s.majority);
    if (!report.vision_path.empty()) std::printf("wrote %s\n", report.vision_path.c_str());
  });
}

}  // namespace edgevln::cli
