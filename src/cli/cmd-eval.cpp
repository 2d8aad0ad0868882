// The closed-loop evaluation commands: episodes, eval, merge, compare, record.
#include <edgevln/edgevln.h>

#include <cstdio>

#include "cli/commands.h"
#include "cli/driver-eval.h"
#include "cli/model-options.h"
#include "cli/shard-options.h"
#include "eval/baseline-agents.h"
#include "eval/episode-generator.h"
#include "eval/evaluator.h"
#include "eval/recorder.h"
#include "eval/results.h"

namespace edgevln::cli {

void add_eval_commands(CLI::App& app) {
  auto episodes = std::make_shared<eval::EpisodesOptions>();
  auto* e =
      app.add_subcommand("episodes", "Generate procedural VLN-CE episodes (+ _gt ground truth)");
  e->add_option("--split", episodes->split, "train | val_seen | val_unseen | test")
      ->capture_default_str();
  e->add_option("--count", episodes->count, "episodes (-1 = R2R-CE's split size)")
      ->capture_default_str()
      ->check(CLI::Validator(
          [](const std::string& text) {
            return text == "-1" || (!text.empty() && text[0] != '-' && text != "0")
                       ? std::string()
                       : "expected -1 (the split's size) or a positive count, found " + text;
          },
          "-1 or > 0"));
  e->add_option("--seed", episodes->seed, "random seed")->capture_default_str();
  e->add_option("--out", episodes->out_path, "FILE.json.gz")->required();
  e->callback([episodes] { g_exit_status = eval::run_episodes_command(*episodes); });

  auto options = std::make_shared<eval::EvalOptions>();
  auto shard = std::make_shared<ShardArgs>();
  auto* v =
      app.add_subcommand("eval", "Closed-loop evaluation, resumable, one JSON line per episode");
  v->add_option("--episodes", options->episodes_path, "VLN-CE episodes .json(.gz)")->required();
  v->add_option("--gt", options->ground_truth_path, "ground truth (default: FILE_gt.json.gz)");
  v->add_option("--agent", options->agent_name, "expert | random | forward | driver")
      ->capture_default_str();
  auto model = std::make_shared<ModelArgs>();
  add_model_options(v, *model, false);
  v->add_option("--out", options->out_dir, "results directory")->required();
  add_shard_options(v, *shard);
  v->add_option("--limit", options->limit, "at most this many episodes (0 = all)")
      ->check(CLI::NonNegativeNumber);
  v->add_option("--seed", options->seed, "seed of the random agent")->capture_default_str();
  auto follower = std::make_shared<sim::FollowerConfig>();
  auto* tolerance =
      v->add_option("--expert-tolerance", follower->tolerance_turns,
                    "--agent expert: turn when the target is more than this many turns off the "
                    "heading (train-backbone --expert-tolerance)")
          ->check(CLI::Range(sim::FollowerConfig::kMinToleranceTurns,
                             sim::FollowerConfig::kMaxToleranceTurns))
          ->capture_default_str();
  v->add_flag("--maps", options->write_maps, "write a top-down map PNG per episode");
  auto write_steps = std::make_shared<bool>(false);
  v->add_flag("--steps", *write_steps,
              "--agent driver: write steps/<episode_id>.jsonl, each step as `run --out` writes it "
              "(chunks, decision margins, timings)");
  add_camera_options(v, options->camera);
  v->callback([options, shard, model, follower, tolerance, write_steps] {
    apply_shard_options(*shard, options.get());
    if (options->agent_name != "driver" && options->agent_name != "expert" &&
        options->agent_name != "random" && options->agent_name != "forward")
      throw Error("--agent: expected expert, random, forward or driver, got \"" +
                  options->agent_name + "\"");
    if (tolerance->count() > 0 && options->agent_name != "expert")
      throw Error("--expert-tolerance applies to --agent expert only, not " + options->agent_name);
    if (options->agent_name != "driver" && !model->stop_head.empty())
      throw Error("--stop-head: only --agent driver runs a stop head, not " + options->agent_name);
    if (options->agent_name != "driver" && *write_steps)
      throw Error("--steps: only --agent driver has steps to write, not " + options->agent_name);
    if (options->agent_name != "driver") {
      g_exit_status = eval::run_eval_command(
          *options, eval::baseline_agent_factory(options->agent_name, options->seed, *follower));
      return;
    }
    auto backbone = load_backbone(*model);
    options->agent_config = backbone_record(*model, backbone);
    if (backbone.stop_head) options->agent_name = "driver+" + backbone.stop_head->kind();
    std::fprintf(stderr, "decoding: %s\nstop head: %s\n",
                 decoding_summary(backbone.driver->options()).c_str(),
                 stop_head_summary(backbone.stop_head.get(), backbone.driver->options()).c_str());
    run_driver_eval(*options, *backbone.driver, *write_steps);
    g_exit_status = 0;
  });

  auto dirs = std::make_shared<std::vector<std::string>>();
  auto merged = std::make_shared<std::string>();
  auto* m = app.add_subcommand("merge", "Combine shard result directories and print the summary");
  m->add_option("dirs", *dirs, "result directories")->required();
  m->add_option("--out", *merged, "write the merged results here");
  auto complete = std::make_shared<bool>(false);
  m->add_flag("--complete", *complete,
              "fail, writing nothing, unless every shard of the split ran to its end");
  m->callback([dirs, merged, complete] {
    g_exit_status = eval::run_merge_command(*dirs, *merged, *complete);
  });

  auto a = std::make_shared<std::string>(), b = std::make_shared<std::string>();
  auto* c = app.add_subcommand("compare", "Episodes one run solved and the other did not");
  c->add_option("a", *a, "result directory A")->required();
  c->add_option("b", *b, "result directory B")->required();
  c->callback([a, b] { g_exit_status = eval::run_compare_command(*a, *b); });

  auto record = std::make_shared<eval::RecordOptions>();
  auto* r =
      app.add_subcommand("record", "Record one episode as a frame directory (RGB, depth, poses)");
  r->add_option("--episodes", record->episodes_path, "episodes file")->required();
  r->add_option("--episode-id", record->episode_id, "episode to record")->required();
  r->add_option("--agent", record->agent_name, "expert | random | forward: the agent that drives")
      ->capture_default_str();
  r->add_option("--out", record->out_dir, "frame directory")->required();
  r->add_option("--max-frames", record->max_frames, "stop recording after this many frames")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  add_camera_options(r, record->camera);
  r->callback([record] { g_exit_status = eval::run_record_command(*record); });
}

}  // namespace edgevln::cli
