// `edgevln stop-head collect|train|tune|replay|init`: the stop heads' life cycle
// (docs/stop-heads.md).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "cli/commands.h"
#include "cli/model-options.h"
#include "cli/shard-options.h"
#include "common/atomic-file.h"
#include "common/sha256.h"
#include "eval/evaluator.h"
#include "eval/gzip-file.h"
#include "eval/results.h"
#include "model/backbone-format.h"
#include "model/gguf-file.h"
#include "stop/collector.h"
#include "stop/head-file.h"
#include "stop/head-trainer.h"
#include "stop/rollout-replay.h"

namespace edgevln::cli {

namespace {

void add_collect_command(CLI::App* parent) {
  auto* cmd = parent->add_subcommand(
      "collect",
      "Closed-loop rollouts of the frozen backbone recording the heads' inputs and labels");
  auto model = std::make_shared<ModelArgs>();
  auto options = std::make_shared<stop::CollectOptions>();
  auto shard = std::make_shared<ShardArgs>();
  add_model_options(cmd, *model, true);
  cmd->add_option("--episodes", options->run.episodes_path, "VLN-CE episodes .json(.gz)")
      ->required();
  cmd->add_option("--gt", options->run.ground_truth_path,
                  "ground truth (default: FILE_gt.json.gz)");
  cmd->add_option("--source", options->source,
                  "own: the backbone drives | expert: the expert drives, the backbone reads")
      ->capture_default_str();
  cmd->add_option("--out", options->run.out_dir, "collection directory (a rerun resumes)")
      ->required();
  add_shard_options(cmd, *shard);
  cmd->add_option("--limit", options->run.limit, "at most this many episodes (0 = all)")
      ->check(CLI::NonNegativeNumber);
  add_camera_options(cmd, options->run.camera);
  cmd->callback([model, options, shard] {
    apply_shard_options(*shard, &options->run);
    if (!model->stop_head.empty())
      throw Error("--stop-head: a collection runs the backbone without a head");
    const model::GgufFile llm_file(model->model);
    const model::LlmConfig config = model::read_llm_config(llm_file);
    ModelArgs args = *model;
    if (args.tap_layers.empty())
      args.tap_layers = stop::default_tap_layers(static_cast<int>(config.n_layer));
    // Shallowest first, once each: the last is the deepest, what a head reads by default.
    std::sort(args.tap_layers.begin(), args.tap_layers.end());
    args.tap_layers.erase(std::unique(args.tap_layers.begin(), args.tap_layers.end()),
                          args.tap_layers.end());
    args.driver.vision_features = true;
    LoadedBackbone backbone = load_backbone(args);
    stop::CollectionMeta meta;
    meta.llm = std::filesystem::path(args.model).filename().string();
    meta.vision = std::filesystem::path(args.vision).filename().string();
    std::fprintf(stderr, "hashing the backbone files...\n");
    meta.llm_sha256 = sha256_file(args.model);
    meta.vision_sha256 = sha256_file(args.vision);
    meta.llm_width = backbone.llm->embedding_dim();
    meta.llm_layers = backbone.llm->layer_count();
    meta.tower_width = backbone.vision->tower_width();
    meta.tap_layers = backbone.llm->tap_layers();
    meta.run = {{"threads", args.threads},
                {"context", args.context},
                {"gpu_layers", args.gpu_layers},
                {"vision_gpu", args.vision_gpu},
                {"exact_attention", args.exact_attention},
                {"repack_weights", !args.no_repack}};
    std::fprintf(stderr, "backbone: %s + %s, taps %s, decoding: %s\n", args.model.c_str(),
                 args.vision.c_str(), nlohmann::json(meta.tap_layers).dump().c_str(),
                 decoding_summary(backbone.driver->options()).c_str());
    const int episodes = stop::run_collect(*options, *backbone.driver, *backbone.llm, meta);
    std::printf("%d episodes in %s\n", episodes, options->run.out_dir.c_str());
  });
}

void add_train_command(CLI::App* parent) {
  auto* cmd = parent->add_subcommand("train", "Train a stop head on collections of one backbone");
  auto dirs = std::make_shared<std::vector<std::string>>();
  auto o = std::make_shared<stop::HeadTrainOptions>();
  auto kind = std::make_shared<std::string>();
  auto loss = std::make_shared<std::string>("mse");
  auto tap = std::make_shared<int>(0);
  cmd->add_option("--collection", *dirs, "collection directory (repeat to join several)")
      ->required();
  cmd->add_option("--kind", *kind, stop::kKindNames)->required();
  cmd->add_option("--tap-layer", *tap,
                  "mlp-hidden, latte: the hidden state read (default: the deepest collected)");
  cmd->add_option("--loss", *loss, "mse | asymmetric-mse")->capture_default_str();
  cmd->add_option("--asymmetry", o->head.asymmetry,
                  "asymmetric-mse: weight of a rank above its target")
      ->capture_default_str();
  cmd->add_option("--mlp-widths", o->head.mlp_widths, "MLP kinds: hidden layer widths")
      ->delimiter(',')
      ->capture_default_str();
  cmd->add_option("--rollouts", o->rollouts,
                  "successful: the backbone's solved episodes (the paper's recipe) | all")
      ->capture_default_str();
  cmd->add_option("--out", o->out_dir, "head.gguf, checkpoint.gguf, curve.jsonl (a rerun resumes)")
      ->required();
  cmd->add_option("--seed", o->seed, "split, initialisation and batch order")
      ->capture_default_str();
  cmd->add_option("--epochs", o->max_epochs, "most epochs")->capture_default_str();
  cmd->add_option("--patience", o->patience,
                  "epochs without a better validation loss before stopping")
      ->capture_default_str();
  cmd->add_option("--batch", o->batch_rows, "decisions per optimizer step")->capture_default_str();
  cmd->add_option("--lr", o->optimizer.learning_rate, "AdamW learning rate")->capture_default_str();
  cmd->add_option("--weight-decay", o->optimizer.weight_decay, "AdamW decoupled weight decay")
      ->capture_default_str();
  cmd->add_option("--val-fraction", o->val_fraction, "episodes held out for early stopping")
      ->capture_default_str();
  cmd->add_option("--test-fraction", o->test_fraction, "episodes held out for the test loss")
      ->capture_default_str();
  cmd->add_option("--threads", o->threads, "CPU threads")->capture_default_str();
  cmd->callback([dirs, o, kind, loss, tap] {
    const stop::HeadKind k = stop::parse_kind(*kind, "--kind");
    const stop::Loss chosen_loss = stop::parse_loss(*loss, "--loss");
    const stop::Collection collection(*dirs);
    const auto& taps = collection.meta().tap_layers;
    const int layer =
        *tap > 0 ? *tap : (taps.empty() ? -1 : *std::max_element(taps.begin(), taps.end()));
    stop::HeadConfig head = stop::default_head_config(k, collection.meta().llm_width,
                                                      collection.meta().tower_width, layer);
    head.mlp_widths = o->head.mlp_widths;
    head.asymmetry = o->head.asymmetry;
    head.loss = chosen_loss;
    o->head = head;
    const stop::HeadTrainReport r = stop::train_stop_head(collection, *o);
    std::printf(
        "%s: %s trained on %zu episodes (%zu decisions, %.1f %% with a target above 0); "
        "best epoch %d of %d, validation loss %.5f (%zu episodes), test loss %.5f (%zu "
        "episodes)\n",
        r.head_path.c_str(), kind->c_str(), r.train_episodes, r.train_decisions,
        100 * r.positive_fraction, r.best_epoch, r.epochs, r.best_val_loss, r.val_episodes,
        r.test_loss, r.test_episodes);
  });
}

void print_score(const stop::TriggerScore& s, const char* mark) {
  std::printf(
      "%s threshold %.2f  margin %.2f  min_steps %d   SR %6.2f  OSR %6.2f  SPL %6.2f  NE "
      "%5.2f  fired %d  corrected %d  broken %d\n",
      mark, static_cast<double>(s.trigger.threshold), static_cast<double>(s.trigger.margin),
      s.trigger.min_steps, 100 * s.summary.success, 100 * s.summary.oracle_success,
      100 * s.summary.spl, s.summary.ne, s.fired, s.corrected, s.broken);
}

void add_tune_command(CLI::App* parent) {
  auto* cmd = parent->add_subcommand(
      "tune",
      "Choose the trigger by a grid search on a split's collection and write it into the head");
  auto head_path = std::make_shared<std::string>();
  auto dirs = std::make_shared<std::vector<std::string>>();
  auto grid = std::make_shared<stop::TriggerGrid>();
  auto out = std::make_shared<std::string>();
  auto table = std::make_shared<std::string>();
  auto report_only = std::make_shared<bool>(false);
  cmd->add_option("--head", *head_path, "stop-head GGUF")->required();
  cmd->add_option("--collection", *dirs,
                  "the backbone's own rollouts on the tuning split (not the one you report)")
      ->required();
  cmd->add_option("--thresholds", grid->thresholds, "threshold grid")
      ->delimiter(',')
      ->capture_default_str();
  cmd->add_option("--margins", grid->margins, "margin grid")->delimiter(',')->capture_default_str();
  cmd->add_option("--min-steps", grid->min_steps, "min_steps grid")
      ->delimiter(',')
      ->capture_default_str();
  cmd->add_option("--out", *out, "write the tuned head here (default: over --head)");
  cmd->add_option("--table", *table, "write every grid cell's figures here (CSV)");
  cmd->add_flag("--report-only", *report_only,
                "write no head: e.g. the upper bound of tuning on the reported split itself");
  cmd->callback([head_path, dirs, grid, out, table, report_only] {
    for (float v : grid->thresholds)
      if (!(v >= 0 && v <= 1))
        throw Error("--thresholds: found " + std::to_string(v) + ", expected 0..1");
    for (float v : grid->margins)
      if (!(v >= 0 && v <= 1))
        throw Error("--margins: found " + std::to_string(v) + ", expected 0..1");
    for (int v : grid->min_steps)
      if (v < 0) throw Error("--min-steps: found " + std::to_string(v) + ", expected >= 0");
    if (grid->thresholds.empty() || grid->margins.empty() || grid->min_steps.empty())
      throw Error("stop-head tune: every grid axis needs at least one value");
    const auto head = StopHead::load(*head_path);
    const stop::Collection collection(*dirs);
    stop::require_same_backbone(*head, collection);
    const auto ranks = stop::rank_episodes(*head, collection);
    const auto scores = stop::score_triggers(collection, ranks, *grid);
    const stop::TriggerScore& best = stop::best_trigger(scores);
    int successes = 0;
    for (const auto& e : collection.episodes()) successes += e.result.success;
    std::printf(
        "%s on %s: %zu episodes, SR without the head %.2f %%\n", head_path->c_str(),
        collection.where().c_str(), collection.episodes().size(),
        100.0 * successes / static_cast<double>(std::max<size_t>(1, collection.episodes().size())));
    for (const auto& s : scores) print_score(s, &s == &best ? "*" : " ");
    if (!table->empty()) {
      std::string csv = "threshold,margin,min_steps,sr,osr,spl,ne,fired,corrected,broken\n";
      char line[256];
      for (const auto& s : scores) {
        std::snprintf(line, sizeof(line), "%.3f,%.3f,%d,%.4f,%.4f,%.4f,%.4f,%d,%d,%d\n",
                      static_cast<double>(s.trigger.threshold),
                      static_cast<double>(s.trigger.margin), s.trigger.min_steps,
                      100 * s.summary.success, 100 * s.summary.oracle_success, 100 * s.summary.spl,
                      s.summary.ne, s.fired, s.corrected, s.broken);
        csv += line;
      }
      write_file_atomic(*table, csv);
    }
    if (*report_only) {
      std::printf("chosen (not written): threshold %.2f margin %.2f min_steps %d\n",
                  static_cast<double>(best.trigger.threshold),
                  static_cast<double>(best.trigger.margin), best.trigger.min_steps);
      return;
    }
    stop::HeadFile file = stop::read_head_file(*head_path);
    file.config.trigger = best.trigger;
    char tuning[512];
    std::snprintf(tuning, sizeof(tuning), "tuned on %s (%zu episodes): SR %.2f %%, OSR %.2f %%",
                  collection.where().c_str(), collection.episodes().size(),
                  100 * best.summary.success, 100 * best.summary.oracle_success);
    file.config.trigger_tuning = tuning;
    const std::string target = out->empty() ? *head_path : *out;
    stop::write_head_file(target, file);
    std::printf("wrote %s: trigger threshold %.2f margin %.2f min_steps %d\n", target.c_str(),
                static_cast<double>(best.trigger.threshold),
                static_cast<double>(best.trigger.margin), best.trigger.min_steps);
  });
}

void add_replay_command(CLI::App* parent) {
  auto* cmd = parent->add_subcommand(
      "replay", "Results of a stop head on a split, exactly, from the backbone's own rollouts");
  auto head_path = std::make_shared<std::string>();
  auto dirs = std::make_shared<std::vector<std::string>>();
  auto out = std::make_shared<std::string>();
  auto threshold = std::make_shared<float>(std::nanf(""));
  auto margin = std::make_shared<float>(std::nanf(""));
  auto min_steps = std::make_shared<int>(-1);
  auto traces = std::make_shared<std::string>();
  cmd->add_option("--head", *head_path, "stop-head GGUF (none: the backbone's own results)");
  cmd->add_option("--ranks", *traces,
                  "write per episode the decisions' steps, ranks, targets and distances, and where "
                  "the trigger fired (JSON lines)");
  cmd->add_option("--collection", *dirs, "the backbone's own rollouts on the split")->required();
  cmd->add_option("--out", *out, "results.jsonl and summary.json, as `eval` writes them")
      ->required();
  cmd->add_option("--stop-threshold", *threshold, "trigger threshold (default: the head file's)")
      ->check(CLI::Range(0.0, 1.0));
  cmd->add_option("--stop-margin", *margin, "trigger margin (default: the head file's)")
      ->check(CLI::Range(0.0, 1.0));
  cmd->add_option("--stop-min-steps", *min_steps, "trigger min_steps (default: the head file's)")
      ->check(CLI::NonNegativeNumber);
  cmd->callback([head_path, dirs, out, threshold, margin, min_steps, traces] {
    if (!traces->empty() && head_path->empty()) throw Error("--ranks: needs --head");
    const stop::Collection collection(*dirs);
    if (collection.meta().source != "own")
      throw Error(collection.where() + ": source '" + collection.meta().source +
                  "': a replay needs the backbone's own rollouts (collect --source own)");
    std::unique_ptr<StopHead> head;
    std::vector<std::vector<float>> ranks;
    StopTrigger trigger;
    if (!head_path->empty()) {
      head = StopHead::load(*head_path);
      stop::require_same_backbone(*head, collection);
      ranks = stop::rank_episodes(*head, collection);
      trigger = head->trigger();
      if (!std::isnan(*threshold)) trigger.threshold = *threshold;
      if (!std::isnan(*margin)) trigger.margin = *margin;
      if (*min_steps >= 0) trigger.min_steps = *min_steps;
    }
    const std::string agent = head ? "driver+" + head->kind() : "driver";
    std::vector<eval::EpisodeResult> results;
    std::string rank_lines;
    int fired = 0;
    for (size_t i = 0; i < collection.episodes().size(); ++i) {
      const stop::CollectedEpisode& e = collection.episodes()[i];
      const int at = head ? stop::first_firing(ranks[i], trigger) : -1;
      fired += at >= 0;
      results.push_back(stop::replay_episode(e, at, agent));
      if (!traces->empty() && head)
        rank_lines += nlohmann::json({{"episode_id", e.episode_id},
                                      {"success_without_head", e.result.success},
                                      {"success", results.back().success},
                                      {"decision_steps", e.decision_steps},
                                      {"ranks", ranks[i]},
                                      {"targets", stop::episode_targets(e)},
                                      {"distances", e.distances},
                                      {"fired_decision", at}})
                          .dump() +
                      "\n";
    }
    if (!traces->empty()) write_file_atomic(*traces, rank_lines);
    make_directories(*out);
    std::string lines;
    for (const auto& r : results) lines += eval::result_to_json_line(r) + "\n";
    write_file_atomic(*out + "/results.jsonl", lines);
    const eval::EvalSummary summary = eval::summarize(results, static_cast<int>(results.size()));
    eval::write_maybe_gzip(*out + "/summary.json", eval::summary_to_json(summary) + "\n");
    eval::print_summary_table(stdout, summary);
    if (head)
      std::printf(
          "stop head %s (threshold %.2f margin %.2f min_steps %d) ended %d of %zu episodes\n",
          head->path().c_str(), static_cast<double>(trigger.threshold),
          static_cast<double>(trigger.margin), trigger.min_steps, fired, results.size());
  });
}

void add_init_command(CLI::App* parent) {
  auto* cmd = parent->add_subcommand(
      "init",
      "A stop head with seeded initial weights for a backbone's widths (sizes, cost benches)");
  auto kind = std::make_shared<std::string>();
  auto model = std::make_shared<std::string>();
  auto vision = std::make_shared<std::string>();
  auto shape = std::make_shared<std::string>();
  auto tap = std::make_shared<int>(0);
  auto seed = std::make_shared<uint64_t>(0);
  auto out = std::make_shared<std::string>();
  cmd->add_option("--kind", *kind, stop::kKindNames)->required();
  cmd->add_option("--model", *model, "LLM GGUF whose widths the head reads");
  cmd->add_option("--vision", *vision, "vision GGUF");
  cmd->add_option("--shape", *shape, "streamvln-8b: the 8B widths without files");
  cmd->add_option("--tap-layer", *tap, "hidden state read (default: the paper's 24 of 28, scaled)");
  cmd->add_option("--seed", *seed, "initial weights")->capture_default_str();
  cmd->add_option("--out", *out, "stop-head GGUF")->required();
  cmd->callback([kind, model, vision, shape, tap, seed, out] {
    int llm_width = 0, layers = 0, tower = 0;
    if (*shape == "streamvln-8b") {
      llm_width = 3584;
      layers = 28;
      tower = 1152;
    } else if (!shape->empty()) {
      throw Error("--shape: found '" + *shape + "', expected streamvln-8b");
    } else {
      if (model->empty() || vision->empty())
        throw Error("--model and --vision (or --shape) are required");
      const model::LlmConfig l = model::read_llm_config(model::GgufFile(*model));
      llm_width = static_cast<int>(l.n_embd);
      layers = static_cast<int>(l.n_layer);
      tower = static_cast<int>(model::read_vision_config(model::GgufFile(*vision)).width);
    }
    const int layer = *tap > 0 ? *tap : stop::default_head_tap_layer(layers);
    stop::HeadConfig c =
        stop::default_head_config(stop::parse_kind(*kind, "--kind"), llm_width, tower, layer);
    c.training = "{\"init\": {\"seed\": " + std::to_string(*seed) + "}}";
    stop::write_head_file(*out, {c, stop::initial_weights(c, *seed)});
    std::fputs(stop::describe_head_file(*out).c_str(), stdout);
  });
}

}  // namespace

void add_stop_head_command(CLI::App& app) {
  auto* cmd =
      app.add_subcommand("stop-head", "Stop heads (LATTE and the paper's other candidates)");
  cmd->require_subcommand(1);
  add_collect_command(cmd);
  add_train_command(cmd);
  add_tune_command(cmd);
  add_replay_command(cmd);
  add_init_command(cmd);
}

}  // namespace edgevln::cli
