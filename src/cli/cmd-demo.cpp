// `edgevln demo`, the main job: the shipped reference model navigating procedural val_unseen
// episodes in closed loop through the real driver, with the metrics, the latency breakdown and
// a top-down map per episode.
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "cli/commands.h"
#include "cli/data-dir.h"
#include "cli/driver-eval.h"
#include "cli/model-options.h"
#include "eval/episode-generator.h"
#include "eval/evaluator.h"
#include "model/backbone-format.h"
#include "model/gguf-file.h"
#include "report/html-report.h"
#include "train/reference-model.h"

namespace edgevln::cli {

namespace {

struct DemoArgs {
  std::string model_dir;  // empty: the shipped reference model
  std::string out = "out/demo";
  int episodes = 30;
  bool full = false;
  int threads = 0;
  bool no_stop_head = false;
};

// The stop head shipped beside the backbone (data/README.md).
constexpr const char* kShippedStopHead = "latte.gguf";

}  // namespace

void add_demo_command(CLI::App& app) {
  auto a = std::make_shared<DemoArgs>();
  auto* cmd = app.add_subcommand(
      "demo", "Closed-loop evaluation of the shipped reference model on procedural val_unseen");
  cmd->add_option("--model-dir", a->model_dir,
                  "folder with llm.gguf and vision.gguf (default: the shipped reference model, " +
                      data_path_for_help("reference-model") + ")");
  cmd->add_option("--episodes", a->episodes, "the first N val_unseen episodes")
      ->capture_default_str();
  cmd->add_flag("--full", a->full, "all 1839 val_unseen episodes");
  cmd->add_option("--out", a->out, "episodes, results and maps go here (a rerun resumes)")
      ->capture_default_str();
  cmd->add_option("--threads", a->threads, "CPU threads (0 = all)");
  cmd->add_flag("--no-stop-head", a->no_stop_head,
                std::string("run without the shipped stop head (") + kShippedStopHead + ")");
  cmd->callback([a] {
    namespace fs = std::filesystem;
    const std::string model_dir =
        a->model_dir.empty() ? data_path("reference-model") : a->model_dir;
    fs::create_directories(a->out);
    eval::EvalOptions o;
    o.episodes_path = (fs::path(a->out) / "val_unseen.json.gz").string();
    if (!fs::exists(o.episodes_path)) {
      eval::EpisodesOptions g;
      g.split = "val_unseen";
      g.seed = 0;
      g.out_path = o.episodes_path;
      eval::write_episode_files(g);
    }
    // The file's edgevln.driver.* keys decide the decoding, as in `run`; a file with none of
    // them, written before they existed, gets the reference decoding it was trained with.
    ModelArgs model;
    model.model = (fs::path(model_dir) / "llm.gguf").string();
    model.vision = (fs::path(model_dir) / "vision.gguf").string();
    model.threads = a->threads;
    const fs::path head = fs::path(model_dir) / kShippedStopHead;
    if (!a->no_stop_head && fs::exists(head)) model.stop_head = head.string();
    const model::TrainedDecoding trained =
        model::read_trained_decoding(model::GgufFile(model.model));
    if (!trained.constrain_to_actions && !trained.min_chunk_actions && !trained.max_chunk_actions)
      model.driver = train::reference_driver_options();
    const LoadedBackbone backbone = load_backbone(model);
    Driver& driver = *backbone.driver;
    std::printf("model: %s + %s\ndecoding: %s\nstop head: %s\n", model.model.c_str(),
                model.vision.c_str(), decoding_summary(driver.options()).c_str(),
                stop_head_summary(backbone.stop_head.get(), driver.options()).c_str());
    std::fflush(stdout);

    o.agent_name = "driver";
    o.limit = a->full ? 0 : a->episodes;
    o.out_dir = (fs::path(a->out) / ((a->full ? "val_unseen-full"
                                              : "val_unseen-first-" + std::to_string(a->episodes)) +
                                     (backbone.stop_head ? "" : "-no-stop-head")))
                    .string();
    o.agent_config = backbone_record(model, backbone);
    o.write_maps = true;
    o.camera = train::reference_camera();
    run_driver_eval(o, driver);
    std::printf("results and maps: %s\n", o.out_dir.c_str());
    const std::string report_path = o.out_dir + "/report.html";
    report::write_report({o.out_dir}, report_path);
    std::printf("report: %s\n", report_path.c_str());
  });
}

}  // namespace edgevln::cli
