#include "cli/model-options.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "model/backbone-format.h"
#include "model/gguf-file.h"
#include "stop/head-file.h"

namespace edgevln::cli {

void add_model_options(CLI::App* cmd, ModelArgs& a, bool required) {
  auto* model = cmd->add_option("--model", a.model, "LLM GGUF");
  auto* vision = cmd->add_option("--vision", a.vision, "vision GGUF");
  if (required) {
    model->required();
    vision->required();
  }
  cmd->add_option("--strategy", a.strategy,
                  "fast | faithful | pipelined (fast, with background work between calls)")
      ->capture_default_str();
  cmd->add_option("--gpu-layers", a.gpu_layers, "LLM layers on the GPU backend");
  cmd->add_option("--stop-head", a.stop_head,
                  "stop-head GGUF (docs/stop-heads.md): its trigger may end an episode");
  add_driver_options(cmd, a);
}

void add_driver_options(CLI::App* cmd, ModelArgs& a) {
  const std::string previous_group = cmd->option_defaults()->get_group();
  cmd->option_defaults()->group(kDriverOptionsGroup);
  cmd->add_option("--context", a.context, "KV cache tokens")
      ->capture_default_str()
      ->check(CLI::Range(16, std::numeric_limits<int>::max()));
  cmd->add_option("--threads", a.threads, "CPU threads (0 = all)");
  cmd->add_flag("--exact-attention", a.exact_attention,
                "F32 KV cache, no flash attention (as training computes; slower)");
  cmd->add_flag("--vision-gpu", a.vision_gpu, "run the vision tower on the GPU backend");
  cmd->add_flag("--no-repack", a.no_repack,
                "CPU: keep weights only in the mapped file (no repacked copy; slower matmuls)");
  cmd->add_option("--load", a.load,
                  "auto | mmap | read: map the LLM file, or read it into memory (auto: read when "
                  "the CPU repacks weights, so they are held once)")
      ->capture_default_str()
      ->check(CLI::IsMember({"auto", "mmap", "read"}));
  cmd->add_option("--tap-layer", a.tap_layers,
                  "HF hidden_states indices to tap, e.g. 20,24 (the stop head's is added)")
      ->delimiter(',');
  cmd->add_option("--stop-threshold", a.stop_threshold,
                  "stop head trigger: running maximum to exceed (default: the head file's)")
      ->check(CLI::Range(0.0, 1.0));
  cmd->add_option("--stop-margin", a.stop_margin,
                  "stop head trigger: drop below the maximum (default: the head file's)")
      ->check(CLI::Range(0.0, 1.0));
  cmd->add_option("--stop-min-steps", a.stop_min_steps,
                  "stop head trigger: decisions before it may fire (default: the head file's)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--window", a.driver.window_steps, "steps per KV window")->capture_default_str();
  cmd->add_option("--memory-frames", a.driver.memory_frames, "memory frames re-injected")
      ->capture_default_str();
  cmd->add_option("--max-new-tokens", a.driver.max_new_tokens, "generation limit per call")
      ->capture_default_str();
  cmd->add_option("--redo-margin", a.driver.redo_margin,
                  "fast/pipelined: redo a call the faithful way when its decision margin is below "
                  "this (negative: calibrate on a probe turn; 0: never)")
      ->capture_default_str();
  const DriverOptions defaults;
  // No --constrain=false: a value would read as "not given" and fall back to the file's key.
  auto* constrain = cmd->add_flag("--constrain", a.constrain,
                                  "restrict decoding to StreamVLN's answer grammar (default: the "
                                  "model file's edgevln.driver keys, else off)")
                        ->disable_flag_override();
  cmd->add_flag("--no-constrain", a.no_constrain,
                "plain greedy decoding whatever the model file says")
      ->disable_flag_override()
      ->excludes(constrain);
  cmd->add_option("--min-chunk", a.min_chunk,
                  "fewest actions per chunk with --constrain (default: the model file's, else " +
                      std::to_string(defaults.min_chunk_actions) + ")")
      ->check(CLI::Range(1, model::kMaxChunkActions));
  cmd->add_option("--max-chunk", a.max_chunk,
                  "most actions per chunk with --constrain (default: the model file's, else " +
                      std::to_string(defaults.max_chunk_actions) + ")")
      ->check(CLI::Range(1, model::kMaxChunkActions));
  cmd->add_flag("--full-head", a.full_head,
                "with --constrain: llama.cpp's full output head, not the grammar's 5 rows "
                "(same choices, slower; for checks)");
  cmd->add_flag("--random-phrase", a.driver.random_image_phrase,
                "pick the image phrase at random among StreamVLN's evaluation phrases");
  cmd->add_option("--phrase-seed", a.driver.phrase_seed, "seed of --random-phrase");
  cmd->add_flag("--no-prune", a.no_prune, "disable voxel pruning of memory tokens");
  cmd->add_option("--voxel", a.driver.prune.voxel_size_m, "pruning voxel edge, metres")
      ->capture_default_str();
  cmd->add_option("--bucket", a.driver.prune.bucket_steps, "pruning temporal bucket K, steps")
      ->capture_default_str();
  cmd->add_option("--theta", a.driver.prune.min_kept_fraction,
                  "drop a memory frame keeping less than this fraction")
      ->capture_default_str()
      ->check(CLI::Range(0.0f, 1.0f));
  cmd->option_defaults()->group(previous_group);
}

void add_camera_options(CLI::App* cmd, sim::CameraConfig& camera) {
  cmd->add_option("--width", camera.width, "camera width in pixels")->capture_default_str();
  cmd->add_option("--height", camera.height, "camera height in pixels")->capture_default_str();
  cmd->add_option("--hfov", camera.hfov_deg, "horizontal field of view, degrees")
      ->capture_default_str();
}

std::vector<std::string> given_driver_options(const CLI::App& cmd) {
  std::vector<std::string> words;
  for (const CLI::Option* option : cmd.get_options()) {
    if (option->get_group() != kDriverOptionsGroup || option->count() == 0) continue;
    if (option->get_expected_max() == 0) {  // a flag: repeat its name
      for (size_t i = 0; i < option->count(); ++i) words.push_back(option->get_name());
      continue;
    }
    for (const auto& value : option->results()) {
      words.push_back(option->get_name());
      words.push_back(value);
    }
  }
  return words;
}

DriverOptions driver_options(const ModelArgs& a) {
  DriverOptions options = a.driver;
  options.strategy = strategy_from_name(a.strategy);
  options.prune.enabled = !a.no_prune;
  options.restricted_head = !a.full_head;
  const bool trigger_given =
      !std::isnan(a.stop_threshold) || !std::isnan(a.stop_margin) || a.stop_min_steps >= 0;
  if (trigger_given) {
    if (a.stop_head.empty())
      throw Error("--stop-threshold/--stop-margin/--stop-min-steps: given without --stop-head");
    StopTrigger trigger = StopHead::load(a.stop_head)->trigger();
    if (!std::isnan(a.stop_threshold)) trigger.threshold = a.stop_threshold;
    if (!std::isnan(a.stop_margin)) trigger.margin = a.stop_margin;
    if (a.stop_min_steps >= 0) trigger.min_steps = a.stop_min_steps;
    options.stop_trigger = trigger;
  }
  // The flags over the file's trained decoding over the defaults.
  if (!a.model.empty()) options = trained_driver_options(a.model, options);
  if (a.no_constrain || a.constrain) options.constrain_to_actions = a.constrain;
  if (a.min_chunk) options.min_chunk_actions = a.min_chunk;
  if (a.max_chunk) options.max_chunk_actions = a.max_chunk;
  if (options.constrain_to_actions && options.min_chunk_actions > options.max_chunk_actions)
    throw Error("chunk lengths " + std::to_string(options.min_chunk_actions) + ".." +
                std::to_string(options.max_chunk_actions) + " (--min-chunk/--max-chunk, else " +
                a.model + "'s " + model::keys::kDriverMinChunk + "/" +
                model::keys::kDriverMaxChunk + "): expected min <= max");
  return options;
}

std::string decoding_summary(const DriverOptions& o) {
  if (!o.constrain_to_actions) return "plain greedy (not constrained to the answer grammar)";
  return "constrained to the answer grammar, " + std::to_string(o.min_chunk_actions) + ".." +
         std::to_string(o.max_chunk_actions) + " actions per chunk, " +
         (o.restricted_head ? "logits of its 5 tokens only" : "llama.cpp's full output head");
}

std::string stop_head_summary(const StopHead* head, const DriverOptions& options) {
  if (!head) return "none";
  const StopTrigger t = options.stop_trigger.value_or(head->trigger());
  char line[256];
  std::snprintf(line, sizeof(line), "%s (%s), trigger threshold %.3g margin %.3g min_steps %d%s",
                head->path().c_str(), head->kind().c_str(), static_cast<double>(t.threshold),
                static_cast<double>(t.margin), t.min_steps,
                options.stop_trigger ? " (from the flags)" : "");
  return line;
}

LoadedBackbone load_models(const ModelArgs& a) {
  if (a.model.empty() || a.vision.empty()) throw Error("--model and --vision are required");
  LoadedBackbone b;
  std::vector<int> taps = a.tap_layers;
  if (!a.stop_head.empty()) {
    b.stop_head = StopHead::load(a.stop_head);
    // Before the LLM is asked to tap the head's layer: the head's widths against the files.
    const model::LlmConfig llm = model::read_llm_config(model::GgufFile(a.model));
    stop::check_head_fits(
        *b.stop_head, a.stop_head, static_cast<int>(llm.n_embd), static_cast<int>(llm.n_layer),
        static_cast<int>(model::read_vision_config(model::GgufFile(a.vision)).width));
    const int layer = b.stop_head->tap_layer();
    if (layer >= 1 && std::find(taps.begin(), taps.end(), layer) == taps.end())
      taps.push_back(layer);
  }
  RuntimeOptions runtime;
  runtime.threads = a.threads;
  runtime.gpu_layers = a.gpu_layers;
  runtime.vision_gpu = a.vision_gpu;
  runtime.repack_weights = !a.no_repack;
  runtime.weight_loading = a.load == "mmap"   ? RuntimeOptions::WeightLoading::mapped
                           : a.load == "read" ? RuntimeOptions::WeightLoading::read
                                              : RuntimeOptions::WeightLoading::automatic;
  LanguageModel::Options llm_options;
  llm_options.context = a.context;
  llm_options.tap_layers = taps;
  llm_options.exact_attention = a.exact_attention;
  // The pipelined driver prefills the next window on a second sequence.
  if (strategy_from_name(a.strategy) == DriverOptions::Strategy::Pipelined)
    llm_options.sequences = 2;
  b.llm = LanguageModel::load(a.model, llm_options, runtime);
  b.vision = VisionEncoder::load(a.vision, runtime);
  if (b.stop_head) b.stop_head->check_backbone(*b.vision, *b.llm);
  return b;
}

nlohmann::json backbone_record(const ModelArgs& a, const LoadedBackbone& b) {
  nlohmann::json record = {
      {"model", a.model},
      {"vision", a.vision},
      {"strategy", a.strategy},
      {"decoding", decoding_summary(b.driver->options())},
      {"stop_head", stop_head_summary(b.stop_head.get(), b.driver->options())}};
  return record;
}

LoadedBackbone load_backbone(const ModelArgs& a) {
  const DriverOptions options = driver_options(a);
  LoadedBackbone b = load_models(a);
  b.driver = Driver::create(*b.vision, *b.llm, options, b.stop_head.get());
  return b;
}

}  // namespace edgevln::cli
