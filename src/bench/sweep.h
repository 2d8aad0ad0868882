// The configurations `edgevln bench` sweeps: backbone files x driver strategy x GPU-offload
// layers x stop head, each axis validated before anything runs.
#pragma once

#include <string>
#include <vector>

namespace edgevln::bench {

struct Backbone {
  std::string label;  // short name in tables: the LLM file's folder unless given
  std::string llm, vision;
};

struct Configuration {
  Backbone backbone;
  std::string strategy = "fast";  // fast | faithful (DriverOptions::Strategy)
  int gpu_layers = 0;             // RuntimeOptions::gpu_layers
  // "off", a stop-head kind (a seeded head of that kind at the backbone's widths: its cost,
  // not its decisions) or a stop-head GGUF.
  std::string stop_head = "off";
};

// "off" | the kind | the head file's name without its folder and ".gguf".
std::string stop_head_label(const std::string& stop_head);
bool is_stop_head_kind(const std::string& stop_head);

// "tiny-q8_0 fast gpu0 stop-off"
std::string configuration_label(const Configuration& config);

// --model/--vision pairs: one vision file may serve every model, else the counts must match.
std::vector<Backbone> pair_backbones(const std::vector<std::string>& models,
                                     const std::vector<std::string>& visions);

// A list file, one backbone a line: `LLM.gguf VISION.gguf [LABEL]`; blank lines and lines
// starting with '#' are skipped; relative paths are relative to the list file's folder.
std::vector<Backbone> read_backbone_list(const std::string& path);

struct SweepAxes {
  std::vector<Backbone> backbones;
  std::vector<std::string> strategies = {"fast"};
  std::vector<int> gpu_layers = {0};
  std::vector<std::string> stop_heads = {"off"};
  bool gpu_available = false;  // the build has a GPU backend device
};

// Every combination, backbones outermost. Throws edgevln::Error naming the axis and value
// when one is invalid (missing file, unknown strategy, negative or unsupported GPU layers,
// a stop head that is neither "off", a kind nor a file, a value or backbone given twice).
std::vector<Configuration> expand_sweep(SweepAxes axes);

}  // namespace edgevln::bench
