#include "bench/sweep.h"

#include <edgevln/edgevln.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "common/file-kind.h"
#include "stop/head-config.h"

namespace edgevln::bench {

namespace {

namespace fs = std::filesystem;

void require_file(const std::string& path, const std::string& what) {
  if (!fs::is_regular_file(path)) throw Error(what + " '" + path + "': no such file");
}

// Labels left empty become the LLM file's folder name; when two backbones would share a
// label, the LLM path (which differs) is used instead.
void fill_labels(std::vector<Backbone>& backbones) {
  std::vector<std::string> folder(backbones.size());
  for (size_t i = 0; i < backbones.size(); ++i) {
    const fs::path parent = fs::path(backbones[i].llm).parent_path();
    folder[i] =
        parent.empty() ? fs::path(backbones[i].llm).stem().string() : parent.filename().string();
  }
  for (size_t i = 0; i < backbones.size(); ++i) {
    if (!backbones[i].label.empty()) continue;
    const bool unique = std::count(folder.begin(), folder.end(), folder[i]) == 1;
    backbones[i].label = unique ? folder[i] : backbones[i].llm;
  }
}

template <typename T>
void require_distinct(const std::vector<T>& values, const std::string& axis) {
  std::set<T> seen;
  for (const auto& v : values) {
    if (!seen.insert(v).second) {
      std::ostringstream text;
      text << axis << ": " << v << " given twice";
      throw Error(text.str());
    }
  }
}

}  // namespace

bool is_stop_head_kind(const std::string& h) {
  try {
    stop::parse_kind(h, "--stop-head");
    return true;
  } catch (const Error&) {
    return false;
  }
}

std::string stop_head_label(const std::string& h) {
  if (h == "off" || is_stop_head_kind(h)) return h;
  return std::filesystem::path(h).stem().string();
}

std::string configuration_label(const Configuration& config) {
  return config.backbone.label + " " + config.strategy + " gpu" +
         std::to_string(config.gpu_layers) + " stop-" + stop_head_label(config.stop_head);
}

std::vector<Backbone> pair_backbones(const std::vector<std::string>& models,
                                     const std::vector<std::string>& visions) {
  if (models.empty()) return {};
  if (visions.size() != 1 && visions.size() != models.size())
    throw Error("--vision: expected one file for all " + std::to_string(models.size()) +
                " --model files or one per --model, got " + std::to_string(visions.size()));
  std::vector<Backbone> backbones;
  for (size_t i = 0; i < models.size(); ++i)
    backbones.push_back({"", models[i], visions.size() == 1 ? visions[0] : visions[i]});
  return backbones;
}

std::vector<Backbone> read_backbone_list(const std::string& path) {
  require_regular_input(path);
  std::ifstream in(path);
  if (!in) throw Error(path + ": cannot open backbone list");
  const fs::path base = fs::path(path).parent_path();
  const auto resolve = [&](const std::string& file) {
    return fs::path(file).is_absolute() || base.empty() ? file : (base / file).string();
  };
  std::vector<Backbone> backbones;
  int number = 0;
  for (std::string line; std::getline(in, line);) {
    ++number;
    std::istringstream fields(line);
    Backbone b;
    std::string extra;
    if (!(fields >> b.llm) || b.llm[0] == '#') continue;
    if (!(fields >> b.vision) || (fields >> b.label && fields >> extra))
      throw Error(path + ":" + std::to_string(number) +
                  ": expected 'LLM.gguf VISION.gguf [LABEL]', found '" + line + "'");
    b.llm = resolve(b.llm);
    b.vision = resolve(b.vision);
    backbones.push_back(b);
  }
  if (backbones.empty()) throw Error(path + ": expected at least one backbone line, found none");
  return backbones;
}

std::vector<Configuration> expand_sweep(SweepAxes axes) {
  if (axes.backbones.empty())
    throw Error("bench: no backbone: pass --model/--vision or --backbones FILE");
  if (axes.strategies.empty() || axes.gpu_layers.empty() || axes.stop_heads.empty())
    throw Error("bench: every sweep axis needs at least one value");
  fill_labels(axes.backbones);
  std::vector<std::string> pairs, labels;
  for (const auto& b : axes.backbones) {
    require_file(b.llm, "backbone " + b.label + ": LLM GGUF");
    require_file(b.vision, "backbone " + b.label + ": vision GGUF");
    pairs.push_back(b.llm + " + " + b.vision);
    labels.push_back(b.label);
  }
  require_distinct(pairs, "backbones");
  require_distinct(labels, "backbone labels");
  for (const auto& s : axes.strategies) strategy_from_name(s);
  require_distinct(axes.strategies, "--strategy");
  for (int layers : axes.gpu_layers) {
    if (layers < 0) throw Error("--gpu-layers: expected >= 0, got " + std::to_string(layers));
    if (layers > 0 && !axes.gpu_available)
      throw Error("--gpu-layers " + std::to_string(layers) +
                  ": this build has no GPU backend (only 0 is valid; build llama.cpp with "
                  "GGML_CUDA=ON, docs/building.md)");
  }
  require_distinct(axes.gpu_layers, "--gpu-layers");
  for (const auto& h : axes.stop_heads)
    if (h != "off" && !is_stop_head_kind(h) && !std::filesystem::is_regular_file(h))
      throw Error("--stop-head: '" + h + "' is neither off, a kind (" + stop::kKindNames +
                  ") nor a stop-head file");
  require_distinct(axes.stop_heads, "--stop-head");

  std::vector<Configuration> configs;
  for (const auto& b : axes.backbones)
    for (const auto& s : axes.strategies)
      for (int layers : axes.gpu_layers)
        for (const auto& h : axes.stop_heads) configs.push_back({b, s, layers, h});
  return configs;
}

}  // namespace edgevln::bench
