// `edgevln bench`: a recorded episode replayed through the driver for every configuration
// of a sweep, each repeat in a fresh child process (the hidden `edgevln bench-config`) so
// its peak resident memory is its own (docs/benchmarking.md).
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "bench/child-process.h"
#include "bench/replay.h"
#include "bench/report.h"
#include "bench/sweep.h"
#include "cli/commands.h"
#include "cli/data-dir.h"
#include "cli/model-options.h"
#include "common/atomic-file.h"
#include "eval/frame-directory.h"
#include "model/backbone-format.h"
#include "model/gguf-file.h"
#include "stop/collector.h"
#include "stop/head-file.h"
#include "telemetry/gpu-memory.h"

namespace edgevln::cli {

namespace {

// What the parent passes on to every child unchanged.
struct ReplayArgs {
  std::string frames;  // empty: the shipped episode
  size_t max_frames = 0;
  double idle_seconds = 5;
  double power_rate_hz = 200;
  double action_period_ms = 0;
};

void add_replay_options(CLI::App* cmd, ReplayArgs& a) {
  cmd->add_option("--frames", a.frames,
                  "frame directory to replay (default: the shipped episode, " +
                      data_path_for_help("bench-episode") + ")");
  cmd->add_option("--max-frames", a.max_frames, "replay only the first N frames (0 = all)");
  cmd->add_option("--idle-seconds", a.idle_seconds,
                  "idle draw sampled before each replay when a power sensor exists")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--power-rate", a.power_rate_hz, "power sampling rate, Hz")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  cmd->add_option("--action-period-ms", a.action_period_ms,
                  "wait this long after each step, as a robot executing the action would (the "
                  "pipelined strategy works meanwhile; 500 models a legged robot)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
}

std::vector<std::string> replay_words(const ReplayArgs& a) {
  return {"--frames",           a.frames,
          "--max-frames",       std::to_string(a.max_frames),
          "--idle-seconds",     std::to_string(a.idle_seconds),
          "--power-rate",       std::to_string(a.power_rate_hz),
          "--action-period-ms", std::to_string(a.action_period_ms)};
}

bool has_gpu_device() {
  for (const auto& d : telemetry::backend_devices())
    if (d.gpu) return true;
  return false;
}

// Where the children write their results: --out DIR/runs, else a folder removed at the end.
class RunsFolder {
 public:
  explicit RunsFolder(const std::string& out)
      : path_(out.empty() ? (std::filesystem::temp_directory_path() /
                             ("edgevln-bench-" + std::to_string(::getpid())))
                                .string()
                          : out + "/runs"),
        temporary_(out.empty()) {
    make_directories(path_);
  }
  ~RunsFolder() {
    std::error_code ignored;
    if (temporary_) std::filesystem::remove_all(path_, ignored);
  }
  RunsFolder(const RunsFolder&) = delete;
  RunsFolder& operator=(const RunsFolder&) = delete;
  std::string file(size_t config, int repeat) const {
    return path_ + "/config" + std::to_string(config + 1) + "-repeat" + std::to_string(repeat) +
           ".json";
  }
  // A head of `kind` with seeded weights at the backbone's widths (made once per backbone).
  std::string seeded_head(const std::string& kind, const bench::Backbone& backbone) const {
    const std::string path = path_ + "/stop-head-" + kind + "-" + backbone.label + ".gguf";
    if (std::filesystem::exists(path)) return path;
    const model::LlmConfig llm = model::read_llm_config(model::GgufFile(backbone.llm));
    const int tower =
        static_cast<int>(model::read_vision_config(model::GgufFile(backbone.vision)).width);
    const stop::HeadConfig c = stop::default_head_config(
        stop::parse_kind(kind, "--stop-head"), static_cast<int>(llm.n_embd), tower,
        stop::default_head_tap_layer(static_cast<int>(llm.n_layer)));
    stop::write_head_file(path, {c, stop::initial_weights(c, 0)});
    return path;
  }

 private:
  std::string path_;
  bool temporary_;
};

std::string sensor_note(const bench::ConfigSummary& first) {
  const auto& sensors = first.repeats.front().detail.at("sensors");
  std::string note;
  for (const auto& s : sensors)
    note += (note.empty() ? "" : "; ") + s.at("name").get<std::string>() + ": " +
            s.at("detail").get<std::string>();
  return note;
}

void add_bench_config_command(CLI::App& app) {
  auto* cmd = app.add_subcommand("bench-config", "one repeat of one bench configuration");
  cmd->group("");  // internal: started by `edgevln bench`, not listed in --help
  auto model = std::make_shared<ModelArgs>();
  auto replay = std::make_shared<ReplayArgs>();
  auto result = std::make_shared<std::string>();
  add_model_options(cmd, *model, true);
  add_replay_options(cmd, *replay);
  cmd->add_option("--result", *result, "write the repeat's JSON here")->required();
  cmd->callback([model, replay, result] {
    if (replay->frames.empty()) replay->frames = data_path("bench-episode");
    const eval::FrameDirectory frames(replay->frames);
    // Before anything maps the weights: the page-cache state this repeat starts from.
    std::vector<telemetry::FileResidency> before = {telemetry::file_residency(model->model),
                                                    telemetry::file_residency(model->vision)};
    auto backbone = load_backbone(*model);
    bench::ReplayOptions options;
    options.max_frames = replay->max_frames;
    options.idle_seconds = replay->idle_seconds;
    options.power_rate_hz = replay->power_rate_hz;
    options.action_period_ms = replay->action_period_ms;
    const auto measured =
        bench::measure_replay(*backbone.driver, frames, std::move(before), options);
    write_file_atomic(*result, nlohmann::json(measured).dump());
  });
}

}  // namespace

void add_bench_command(CLI::App& app) {
  add_bench_config_command(app);
  auto* cmd = app.add_subcommand(
      "bench", "Replay a recorded episode through every configuration of a sweep (Table I(a))");
  auto axes = std::make_shared<bench::SweepAxes>();
  auto models = std::make_shared<std::vector<std::string>>();
  auto visions = std::make_shared<std::vector<std::string>>();
  auto list = std::make_shared<std::string>();
  auto replay = std::make_shared<ReplayArgs>();
  auto driver = std::make_shared<ModelArgs>();
  auto repeats = std::make_shared<int>(3);
  auto tolerance = std::make_shared<double>(0.01);
  auto out = std::make_shared<std::string>();
  cmd->add_option("--model", *models, "LLM GGUF (repeat for several backbones)");
  cmd->add_option("--vision", *visions, "vision GGUF: one for all --model, or one per --model");
  cmd->add_option("--backbones", *list, "list file, one 'LLM.gguf VISION.gguf [LABEL]' a line");
  cmd->add_option("--strategy", axes->strategies, "driver strategies: fast,faithful")
      ->delimiter(',')
      ->capture_default_str();
  cmd->add_option("--gpu-layers", axes->gpu_layers, "LLM layers offloaded, e.g. 0,20,99")
      ->delimiter(',')
      ->capture_default_str();
  cmd->add_option("--stop-head", axes->stop_heads,
                  std::string("stop heads: off, a kind (") + stop::kKindNames +
                      ": seeded weights at the backbone's widths, for its cost) or a head GGUF")
      ->delimiter(',')
      ->capture_default_str();
  add_replay_options(cmd, *replay);
  cmd->add_option("--repeats", *repeats, "repeats per configuration")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  cmd->add_option("--residency-tolerance", *tolerance,
                  "start residency within this fraction of idle counts as matched")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1.0));
  cmd->add_option("--out", *out, "write bench.csv, phases.csv, bench.json and runs/ here");
  add_driver_options(cmd, *driver);
  // `driver` only receives the parsed driver options (they reach the children as given, through
  // given_driver_options); the callback holds it so that CLI11 has somewhere to write them.
  cmd->callback([cmd, axes, models, visions, list, replay, driver, repeats, tolerance, out] {
    if (models->empty() && !visions->empty()) throw Error("--vision given without --model");
    if (replay->frames.empty()) replay->frames = data_path("bench-episode");
    const eval::FrameDirectory frames(replay->frames);
    if (frames.size() == 0) throw Error(replay->frames + ": expected frames, found none");
    if (frames.instruction().empty())
      throw Error(replay->frames + "/meta.json: expected an instruction, found none");
    axes->backbones = bench::pair_backbones(*models, *visions);
    if (!list->empty())
      for (auto& b : bench::read_backbone_list(*list)) axes->backbones.push_back(b);
    axes->gpu_available = has_gpu_device();
    const auto configs = bench::expand_sweep(*axes);
    const std::vector<std::string> forwarded = given_driver_options(*cmd);
    // Each backbone decodes as the flags say, else as its file's edgevln.driver keys: check
    // and show that before the first child starts.
    for (const auto& b : axes->backbones) {
      ModelArgs probe = *driver;
      probe.model = b.llm;
      std::fprintf(stderr, "%s: answer decoding: %s\n", b.llm.c_str(),
                   decoding_summary(driver_options(probe)).c_str());
    }
    const size_t steps =
        replay->max_frames == 0 ? frames.size() : std::min(frames.size(), replay->max_frames);

    // Idle residency of every configuration's weights, before the bench runs anything.
    std::vector<double> idle;
    for (const auto& c : configs)
      idle.push_back(bench::resident_fraction({telemetry::file_residency(c.backbone.llm),
                                               telemetry::file_residency(c.backbone.vision)}));
    if (!out->empty()) make_directories(*out);
    const RunsFolder runs(*out);
    std::vector<bench::ConfigSummary> rows;
    for (size_t c = 0; c < configs.size(); ++c) {
      const auto& config = configs[c];
      std::vector<bench::RepeatMeasurement> measured;
      for (int r = 1; r <= *repeats; ++r) {
        std::fprintf(stderr, "[config %zu/%zu, repeat %d/%d] %s: %zu steps\n", c + 1,
                     configs.size(), r, *repeats, bench::configuration_label(config).c_str(),
                     steps);
        std::vector<std::string> words = {"bench-config",
                                          "--model",
                                          config.backbone.llm,
                                          "--vision",
                                          config.backbone.vision,
                                          "--strategy",
                                          config.strategy,
                                          "--gpu-layers",
                                          std::to_string(config.gpu_layers),
                                          "--result",
                                          runs.file(c, r)};
        if (config.stop_head != "off") {
          words.push_back("--stop-head");
          words.push_back(bench::is_stop_head_kind(config.stop_head)
                              ? runs.seeded_head(config.stop_head, config.backbone)
                              : config.stop_head);
        }
        for (const auto& w : replay_words(*replay)) words.push_back(w);
        for (const auto& w : forwarded) words.push_back(w);
        const int status = bench::run_self(words);
        if (status != 0)
          throw Error(bench::configuration_label(config) + ", repeat " + std::to_string(r) +
                      ": the child process exited with status " + std::to_string(status) +
                      " (its error is above)");
        const std::string path = runs.file(c, r);
        nlohmann::json json;
        try {
          json = nlohmann::json::parse(read_file(path));
        } catch (const nlohmann::json::exception& e) {
          throw Error(path + ": not valid JSON (" + e.what() + ")");
        }
        measured.push_back(bench::repeat_from_json(json, path));
      }
      rows.push_back(bench::summarize(config, idle[c], std::move(measured), *tolerance));
    }

    std::printf("%s\n%s", bench::format_table(rows).c_str(), bench::format_phases(rows).c_str());
    std::printf(
        "\n%zu steps of %s, %d repeats each; latency, power and energy are means over repeats;"
        "\npeak RSS (VmHWM) is from the repeat whose start residency matched idle (* = none did:"
        " the closest).\n",
        steps, replay->frames.c_str(), *repeats);
    if (!rows.front().mean_watts)
      std::printf("power: absent (%s)\n", sensor_note(rows.front()).c_str());
    std::printf("power mode and clocks: %s\n",
                telemetry::power_mode_summary(rows.front().power_mode).c_str());
    if (!out->empty()) {
      bench::BenchInfo info{replay->frames,
                            steps,
                            frames.instruction(),
                            *repeats,
                            *tolerance,
                            replay->idle_seconds,
                            replay->power_rate_hz,
                            replay->action_period_ms};
      write_file_atomic(*out + "/bench.csv", bench::summary_csv(rows));
      write_file_atomic(*out + "/phases.csv", bench::phases_csv(rows));
      write_file_atomic(*out + "/bench.json", bench::bench_json(info, rows).dump(2) + "\n");
      std::printf("wrote %s/bench.csv, phases.csv, bench.json\n", out->c_str());
    }
    for (const auto& row : rows) {
      if (row.actions_consistent) continue;
      std::fprintf(stderr, "error: %s: actions differ between repeats (%s)\n",
                   bench::configuration_label(row.config).c_str(), row.action_mismatch.c_str());
      g_exit_status = 1;
    }
  });
}

}  // namespace edgevln::cli
