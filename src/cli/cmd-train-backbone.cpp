// `edgevln train-backbone`: the reference model's recipe (src/train/imitation-run.h).
#include "cli/commands.h"
#include "sim/shortest-path-follower.h"
#include "train/imitation-run.h"

namespace edgevln::cli {

void add_train_backbone_command(CLI::App& app) {
  auto o = std::make_shared<train::ImitationRunOptions>();
  auto schedule = std::make_shared<std::string>("constant");
  auto* cmd = app.add_subcommand(
      "train-backbone",
      "Train the LLM by imitation of the simulator's expert, then on-policy rounds");
  cmd->add_option("--init", o->init_llm, "initial LLM GGUF (edgevln synth)")->required();
  cmd->add_option("--vision", o->vision,
                  "vision GGUF: its tower stays frozen, its projector too unless "
                  "--train-projector (and its last layers unless --train-tower-layers)")
      ->required();
  cmd->add_flag("--train-projector", o->train_projector,
                "train the vision projector with the LLM, from the LLM's loss (each round then "
                "writes its vision.gguf beside its llm.gguf)");
  cmd->add_option("--train-tower-layers", o->train_tower_layers,
                  "with --train-projector: the last tower layers that train too")
      ->capture_default_str();
  cmd->add_option("--episodes", o->episodes_path, "train split episodes .json(.gz)")->required();
  cmd->add_option("--val", o->val_path, "held-out episodes evaluated after each round");
  cmd->add_option("--val-count", o->val_count, "held-out episodes per evaluation")
      ->capture_default_str();
  cmd->add_option("--expert-episodes", o->expert_episodes, "expert rollouts of round 0")
      ->capture_default_str();
  cmd->add_option("--on-policy-episodes", o->on_policy_episodes, "driver rollouts per later round")
      ->capture_default_str();
  cmd->add_option("--rollout-steps", o->rollout_steps, "step limit of on-policy rollouts")
      ->capture_default_str();
  cmd->add_option("--rounds", o->rounds, "rounds (the first imitates the expert)")
      ->capture_default_str();
  cmd->add_option("--epochs", o->epochs, "epochs of round 0")->capture_default_str();
  cmd->add_option("--on-policy-epochs", o->on_policy_epochs,
                  "epochs of each later round (0 = --epochs)")
      ->capture_default_str();
  cmd->add_option("--expert-takeover", o->expert_takeover,
                  "on-policy rounds: probability that the expert takes over at each window "
                  "boundary, for the rest of the episode; a comma-separated list gives one "
                  "value per on-policy round (the last holds for later rounds)")
      ->delimiter(',')
      ->check(CLI::Range(0.0, 1.0))
      ->default_str("0");
  cmd->add_option("--expert-noise", o->expert_noise,
                  "every round: probability that an expert step executes a random other action, "
                  "its label staying the expert's (DART); below 1")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  cmd->add_option("--expert-tolerance", o->expert_tolerance,
                  "the expert turns when its target is more than this many turns (15 degrees) "
                  "off its heading: 0.5 aims closest but zigzags, 1 goes straighter")
      ->check(CLI::Range(sim::FollowerConfig::kMinToleranceTurns,
                         sim::FollowerConfig::kMaxToleranceTurns))
      ->capture_default_str();
  cmd->add_option("--keyframe-weight", o->keyframe_weight,
                  "how many times a keyframe label (one that repeating the previous action "
                  "would miss) counts in the loss")
      ->check(CLI::Range(1, 100))
      ->capture_default_str();
  cmd->add_option("--free-space-poses", o->free_space_poses,
                  "round 0: also this many single frames per expert episode, at random free "
                  "poses of its house, labelled forward when the way ahead is free, else the "
                  "turn towards the more open half (0 = none)")
      ->check(CLI::Range(0, 256))
      ->capture_default_str();
  cmd->add_option("--free-space-metres", o->free_space_metres,
                  "how far ahead the way must be free for a free-space frame's forward label")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--lr", o->learning_rate, "AdamW peak learning rate")->capture_default_str();
  cmd->add_option("--lr-schedule", *schedule,
                  "per round: constant, or cosine (down to a tenth of --lr at the round's end)")
      ->check(CLI::IsMember({"constant", "cosine"}))
      ->capture_default_str();
  cmd->add_option("--warmup-steps", o->warmup_steps, "per round: optimizer steps of linear warm-up")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_option("--accumulate", o->accumulate, "sequences per optimizer step")
      ->capture_default_str();
  cmd->add_option("--seed", o->seed, "seed of the episode order and the trainer")
      ->capture_default_str();
  cmd->add_option("--threads", o->threads, "CPU threads")->capture_default_str();
  cmd->add_option("--width", o->camera.width, "camera width in pixels")->capture_default_str();
  cmd->add_option("--height", o->camera.height, "camera height in pixels")->capture_default_str();
  cmd->add_option("--out", o->out_dir, "output directory (a rerun resumes it)")->required();
  cmd->callback([o, schedule] {
    o->cosine_decay = *schedule == "cosine";
    g_exit_status = train::run_imitation(*o);
  });
}

}  // namespace edgevln::cli
