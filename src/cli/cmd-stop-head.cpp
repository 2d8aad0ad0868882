// `edgevln stop-head collect|train|tune|replay|init`: the stop heads' life cycle
// (docs/stop-heads.md).
#include <cstdio>
#include <filesystem>

#include "cli/commands.h"
#include "cli/model-options.h"
#include "common/sha256.h"
#include "eval/evaluator.h"
#include "model/backbone-format.h"
#include "model/gguf-file.h"
#include "stop/collector.h"

namespace edgevln::cli {

namespace {

void add_collect_command(CLI::App* parent) {
  auto* cmd = parent->add_subcommand(
      "collect", "Closed-loop rollouts of the frozen backbone recording the heads' inputs and labels");
  auto model = std::make_shared<ModelArgs>();
  auto options = std::make_shared<stop::CollectOptions>();
  auto shard = std::make_shared<std::string>("0/1");
  add_model_options(cmd, *model, true);
  cmd->add_option("--episodes", options->run.episodes_path, "VLN-CE episodes .json(.gz)")->required();
  cmd->add_option("--gt", options->run.ground_truth_path, "ground truth (default: FILE_gt.json.gz)");
  cmd->add_option("--source", options->source,
                  "own: the backbone drives | expert: the expert drives, the backbone reads")
      ->capture_default_str();
  cmd->add_option("--out", options->run.out_dir, "collection directory (a rerun resumes)")->required();
  cmd->add_option("--shard", *shard, "i/N: this run takes episodes k with k mod N == i")
      ->capture_default_str();
  cmd->add_option("--limit", options->run.limit, "at most this many episodes (0 = all)");
  add_camera_options(cmd, options->run.camera);
  cmd->callback([model, options, shard] {
    eval::parse_shard(*shard, &options->run.shard_index, &options->run.shard_count);
    if (!model->stop_head.empty())
      throw Error("--stop-head: a collection runs the backbone without a head");
    const GgufFile llm_file(model->model);
    const LlmConfig config = read_llm_config(llm_file);
    ModelArgs args = *model;
    if (args.tap_layers.empty())
      args.tap_layers = stop::default_tap_layers(static_cast<int>(config.n_layer));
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
    std::fprintf(stderr, "backbone: %s + %s, taps %s, decoding: %s\n", args.model.c_str(),
                 args.vision.c_str(), nlohmann::json(meta.tap_layers).dump().c_str(),
                 decoding_summary(backbone.driver->options()).c_str());
    const int episodes = stop::run_collect(*options, *backbone.driver, *backbone.llm, meta);
    std::printf("%d episodes in %s\n", episodes, options->run.out_dir.c_str());
  });
}

}  // namespace

void add_stop_head_command(CLI::App& app) {
  auto* cmd = app.add_subcommand("stop-head", "Stop heads (LATTE and the paper's other candidates)");
  cmd->require_subcommand(1);
  add_collect_command(cmd);
}

}  // namespace edgevln::cli
