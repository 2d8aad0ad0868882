// The flags every command that runs the driver shares (run, eval --agent driver, bench,
// serve), and loading the backbone they name.
#pragma once

#include <edgevln/edgevln.h>

#include "sim/camera.h"

#include <CLI/CLI.hpp>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace edgevln::cli {

struct ModelArgs {
  std::string model, vision;
  std::string strategy = "fast";
  std::string load = "auto";  // --load: auto | mmap | read
  int context = 4096, threads = 0, gpu_layers = 0;
  bool vision_gpu = false, no_prune = false, no_repack = false, exact_attention = false,
       full_head = false;
  // The answer decoding: given on the command line, else the model file's edgevln.driver.*
  // keys, else DriverOptions' defaults (0 = not given).
  bool constrain = false, no_constrain = false;
  int min_chunk = 0, max_chunk = 0;
  std::vector<int> tap_layers;  // besides the stop head's
  std::string stop_head;        // a stop-head GGUF; empty = none
  // The trigger of the stop head file unless given (NaN / -1 = not given).
  float stop_threshold = std::numeric_limits<float>::quiet_NaN();
  float stop_margin = std::numeric_limits<float>::quiet_NaN();
  int stop_min_steps = -1;
  DriverOptions driver;
};

// `required` makes --model/--vision mandatory (run); eval asks for them only with --agent driver.
// These are the backbone files, --strategy, --gpu-layers, --stop-head and add_driver_options'
// flags.
void add_model_options(CLI::App* cmd, ModelArgs& args, bool required);

// The options that are neither the backbone files nor a bench sweep axis (threads, context,
// window, decoding, pruning, ...), in the group kDriverOptionsGroup.
inline constexpr const char* kDriverOptionsGroup = "Driver options";
void add_driver_options(CLI::App* cmd, ModelArgs& args);
// Those of add_driver_options that were given on `cmd`'s command line, as argv words to pass
// them on to a child process unchanged.
std::vector<std::string> given_driver_options(const CLI::App& cmd);

// --width, --height, --hfov of the simulated camera (eval, record, stop-head collect).
void add_camera_options(CLI::App* cmd, sim::CameraConfig& camera);

struct LoadedBackbone {
  std::unique_ptr<VisionEncoder> vision;
  std::unique_ptr<LanguageModel> llm;
  std::unique_ptr<StopHead> stop_head;  // null without --stop-head
  std::unique_ptr<Driver> driver;
};
// The two models the flags name (the LLM tapping the stop head's layer) and the stop head,
// without a driver (serve makes one per session); the head is checked against the models.
LoadedBackbone load_models(const ModelArgs& args);
// The driver settings the flags name, with the answer decoding of the --model file where no
// flag sets it.
DriverOptions driver_options(const ModelArgs& args);
// One line for logs: how the driver decodes under these settings.
std::string decoding_summary(const DriverOptions& options);
// One line for logs: the stop head and the trigger it runs with ("none" without one).
std::string stop_head_summary(const StopHead* head, const DriverOptions& options);
// Both models and a driver on them.
LoadedBackbone load_backbone(const ModelArgs& args);
// The files, decoding and stop head a closed-loop run used, for its run record.
nlohmann::json backbone_record(const ModelArgs& args, const LoadedBackbone& backbone);

}  // namespace edgevln::cli
