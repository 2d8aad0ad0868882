#include "cli/model-options.h"

namespace edgevln::cli {

void add_model_options(CLI::App* cmd, ModelArgs& a, bool required) {
  auto* model = cmd->add_option("--model", a.model, "LLM GGUF");
  auto* vision = cmd->add_option("--vision", a.vision, "vision GGUF");
  if (required) {
    model->required();
    vision->required();
  }
  cmd->add_option("--strategy", a.strategy, "fast | faithful")->capture_default_str();
  cmd->add_option("--gpu-layers", a.gpu_layers, "LLM layers on the GPU backend");
  add_driver_options(cmd, a);
}

void add_driver_options(CLI::App* cmd, ModelArgs& a) {
  const std::string previous_group = cmd->option_defaults()->get_group();
  cmd->option_defaults()->group(kDriverOptionsGroup);
  cmd->add_option("--context", a.context, "KV cache tokens")->capture_default_str();
  cmd->add_option("--threads", a.threads, "CPU threads (0 = all)");
  cmd->add_flag("--exact-attention", a.exact_attention,
                "F32 KV cache, no flash attention (as training computes; slower)");
  cmd->add_flag("--vision-gpu", a.vision_gpu, "run the vision tower on the GPU backend");
  cmd->add_flag("--no-repack", a.no_repack,
                "CPU: keep weights only in the mapped file (no repacked copy; slower matmuls)");
  cmd->add_option("--tap-layer", a.driver.tap_layer, "HF hidden_states index to tap (-1 = none)");
  cmd->add_option("--window", a.driver.window_steps, "steps per KV window")->capture_default_str();
  cmd->add_option("--memory-frames", a.driver.memory_frames, "memory frames re-injected")
      ->capture_default_str();
  cmd->add_option("--max-new-tokens", a.driver.max_new_tokens, "generation limit per call")
      ->capture_default_str();
  cmd->add_flag("--constrain", a.driver.constrain_to_actions,
                "restrict decoding to StreamVLN's answer grammar");
  cmd->add_option("--min-chunk", a.driver.min_chunk_actions,
                  "fewest actions per chunk with --constrain")
      ->capture_default_str();
  cmd->add_option("--max-chunk", a.driver.max_chunk_actions,
                  "most actions per chunk with --constrain")
      ->capture_default_str();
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
      ->capture_default_str();
  cmd->option_defaults()->group(previous_group);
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
  if (a.strategy == "fast") {
    options.strategy = DriverOptions::Strategy::Fast;
  } else if (a.strategy == "faithful") {
    options.strategy = DriverOptions::Strategy::Faithful;
  } else {
    throw Error("--strategy: expected fast or faithful, got '" + a.strategy + "'");
  }
  options.prune.enabled = !a.no_prune;
  return options;
}

LoadedBackbone load_models(const ModelArgs& a) {
  if (a.model.empty() || a.vision.empty()) throw Error("--model and --vision are required");
  RuntimeOptions runtime;
  runtime.threads = a.threads;
  runtime.gpu_layers = a.gpu_layers;
  runtime.vision_gpu = a.vision_gpu;
  runtime.repack_weights = !a.no_repack;
  LanguageModel::Options llm_options;
  llm_options.context = a.context;
  llm_options.tap_layer = a.driver.tap_layer;
  llm_options.exact_attention = a.exact_attention;
  LoadedBackbone b;
  b.llm = LanguageModel::load(a.model, llm_options, runtime);
  b.vision = VisionEncoder::load(a.vision, runtime);
  return b;
}

LoadedBackbone load_backbone(const ModelArgs& a) {
  const DriverOptions options = driver_options(a);
  LoadedBackbone b = load_models(a);
  b.driver = Driver::create(*b.vision, *b.llm, options);
  return b;
}

}  // namespace edgevln::cli
