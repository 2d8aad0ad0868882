#include "stop/head-file.h"

#include <cmath>
#include <cstdio>
#include <sstream>

#include "common/splitmix64.h"
#include "gguf.h"
#include "model/gguf-file.h"
#include "model/gguf-writer.h"

namespace edgevln::stop {

namespace {

constexpr const char* kPrefix = "edgevln.stop_head.";
constexpr uint32_t kVersion = 1;

std::string key(const std::string& name) {
  return kPrefix + name;
}

int read_int(const model::GgufFile& f, const std::string& name) {
  const int64_t v = f.get_integer(key(name));
  if (v < -1 || v > (int64_t{1} << 30))
    throw Error(f.path() + ": " + key(name) + ": found " + std::to_string(v) +
                ", expected -1..2^30");
  return static_cast<int>(v);
}

std::vector<int> read_int_array(const model::GgufFile& f, const std::string& name) {
  const std::string k = key(name);
  const int64_t id = gguf_find_key(f.raw(), k.c_str());
  if (id < 0) throw Error(f.path() + ": missing key '" + k + "' (expected an array of int32)");
  if (gguf_get_kv_type(f.raw(), id) != GGUF_TYPE_ARRAY ||
      gguf_get_arr_type(f.raw(), id) != GGUF_TYPE_INT32)
    throw Error(f.path() + ": key '" + k + "' is not an array of int32");
  const auto* data = static_cast<const int32_t*>(gguf_get_arr_data(f.raw(), id));
  return std::vector<int>(data, data + gguf_get_arr_n(f.raw(), id));
}

}  // namespace

HeadFile read_head_file(const std::string& path) {
  const model::GgufFile f(path);
  if (f.get_string_or("general.architecture", "") != "edgevln-stop-head")
    throw Error(path + ": general.architecture: found '" +
                f.get_string_or("general.architecture", "(none)") +
                "', expected 'edgevln-stop-head' (a stop-head file)");
  const int version = read_int(f, "format_version");
  if (version != static_cast<int>(kVersion))
    throw Error(path + ": " + key("format_version") + ": found " + std::to_string(version) +
                ", expected " + std::to_string(kVersion));
  HeadFile head;
  HeadConfig& c = head.config;
  c.kind = parse_kind(f.get_string(key("kind")), path + ": " + key("kind"));
  c.tap_layer = read_int(f, "tap_layer");
  c.hidden_width = read_int(f, "hidden_width");
  c.vision_width = read_int(f, "vision_width");
  c.instruction_width = read_int(f, "instruction_width");
  if (c.kind == HeadKind::Latte) {
    c.latte.width = read_int(f, "latte.width");
    c.latte.layers = read_int(f, "latte.layers");
    c.latte.heads = read_int(f, "latte.heads");
    c.latte.ffn = read_int(f, "latte.ffn");
    c.latte.buffer = read_int(f, "latte.buffer");
    c.latte.average = read_int(f, "latte.average");
    c.mlp_widths.clear();
  } else {
    c.mlp_widths = read_int_array(f, "mlp_widths");
  }
  c.layer_norm_eps = f.get_f32(key("layer_norm_epsilon"));
  c.loss = parse_loss(f.get_string(key("loss")), path + ": " + key("loss"));
  c.asymmetry = f.get_f32(key("asymmetry"));
  c.trigger.threshold = f.get_f32(key("trigger.threshold"));
  c.trigger.margin = f.get_f32(key("trigger.margin"));
  c.trigger.min_steps = read_int(f, "trigger.min_steps");
  c.trigger_tuning = f.get_string_or(key("trigger.tuning"), "untuned");
  c.backbone_llm = f.get_string_or(key("backbone.llm"), "");
  c.backbone_llm_sha256 = f.get_string_or(key("backbone.llm_sha256"), "");
  c.backbone_vision = f.get_string_or(key("backbone.vision"), "");
  c.backbone_vision_sha256 = f.get_string_or(key("backbone.vision_sha256"), "");
  c.training = f.get_string_or(key("training"), "{}");
  validate_head_config(c, path);

  for (const ParameterSpec& spec : head_parameters(c)) {
    const model::TensorInfo& info = f.require_tensor(spec.name, spec.shape, {GGML_TYPE_F32});
    std::vector<float> data(static_cast<size_t>(spec.elements()));
    f.read_tensor_data(info, data.data());
    for (size_t i = 0; i < data.size(); ++i)
      if (!std::isfinite(data[i]))
        throw Error(path + ": tensor '" + spec.name + "': element " + std::to_string(i) + " is " +
                    std::to_string(data[i]) + ", expected a finite value");
    head.weights.tensors.push_back(std::move(data));
  }
  if (f.tensors().size() != head.weights.tensors.size())
    throw Error(path + ": holds " + std::to_string(f.tensors().size()) + " tensors, expected " +
                std::to_string(head.weights.tensors.size()) + " for a " + kind_name(c.kind) +
                " head");
  return head;
}

void write_head_file(const std::string& path, const HeadFile& head) {
  const HeadConfig& c = head.config;
  validate_head_config(c, path);
  const auto specs = head_parameters(c);
  if (head.weights.tensors.size() != specs.size())
    throw Error(path + ": " + std::to_string(head.weights.tensors.size()) +
                " weight tensors, expected " + std::to_string(specs.size()));
  model::GgufWriter w(path);
  gguf_context* meta = w.meta();
  w.set_string("general.architecture", "edgevln-stop-head");
  w.set_string("general.name", std::string("edgevln-stop-head-") + kind_name(c.kind));
  w.set_u32(key("format_version"), kVersion);
  w.set_string(key("kind"), kind_name(c.kind));
  gguf_set_val_i32(meta, key("tap_layer").c_str(), c.tap_layer);
  gguf_set_val_i32(meta, key("hidden_width").c_str(), c.hidden_width);
  gguf_set_val_i32(meta, key("vision_width").c_str(), c.vision_width);
  gguf_set_val_i32(meta, key("instruction_width").c_str(), c.instruction_width);
  if (c.kind == HeadKind::Latte) {
    gguf_set_val_i32(meta, key("latte.width").c_str(), c.latte.width);
    gguf_set_val_i32(meta, key("latte.layers").c_str(), c.latte.layers);
    gguf_set_val_i32(meta, key("latte.heads").c_str(), c.latte.heads);
    gguf_set_val_i32(meta, key("latte.ffn").c_str(), c.latte.ffn);
    gguf_set_val_i32(meta, key("latte.buffer").c_str(), c.latte.buffer);
    gguf_set_val_i32(meta, key("latte.average").c_str(), c.latte.average);
  } else {
    std::vector<int32_t> widths(c.mlp_widths.begin(), c.mlp_widths.end());
    gguf_set_arr_data(meta, key("mlp_widths").c_str(), GGUF_TYPE_INT32, widths.data(),
                      widths.size());
  }
  w.set_f32(key("layer_norm_epsilon"), c.layer_norm_eps);
  w.set_string(key("loss"), loss_name(c.loss));
  w.set_f32(key("asymmetry"), c.asymmetry);
  w.set_f32(key("trigger.threshold"), c.trigger.threshold);
  w.set_f32(key("trigger.margin"), c.trigger.margin);
  gguf_set_val_i32(meta, key("trigger.min_steps").c_str(), c.trigger.min_steps);
  w.set_string(key("trigger.tuning"), c.trigger_tuning);
  w.set_string(key("backbone.llm"), c.backbone_llm);
  w.set_string(key("backbone.llm_sha256"), c.backbone_llm_sha256);
  w.set_string(key("backbone.vision"), c.backbone_vision);
  w.set_string(key("backbone.vision_sha256"), c.backbone_vision_sha256);
  w.set_string(key("training"), c.training);
  for (size_t i = 0; i < specs.size(); ++i) {
    const auto& t = head.weights.tensors[i];
    if (t.size() != static_cast<size_t>(specs[i].elements()))
      throw Error(path + ": tensor '" + specs[i].name + "' holds " + std::to_string(t.size()) +
                  " floats, expected " + std::to_string(specs[i].elements()));
    for (size_t k = 0; k < t.size(); ++k)
      if (!std::isfinite(t[k]))
        throw Error(path + ": tensor '" + specs[i].name + "': element " + std::to_string(k) +
                    " is not finite (nothing written)");
    w.declare_tensor(specs[i].name, GGML_TYPE_F32, specs[i].shape);
  }
  w.write_header();
  for (size_t i = 0; i < specs.size(); ++i)
    w.write_tensor(specs[i].name, head.weights.tensors[i].data(),
                   head.weights.tensors[i].size() * sizeof(float));
  w.finish();
}

HeadWeights initial_weights(const HeadConfig& config, uint64_t seed) {
  using Init = ParameterSpec::Init;
  HeadWeights weights;
  uint64_t state = seed;
  const auto uniform = [&state](float bound) {
    const double u = static_cast<double>(splitmix64(&state) >> 11) * (1.0 / 9007199254740992.0);
    return static_cast<float>((2.0 * u - 1.0) * bound);
  };
  for (const ParameterSpec& spec : head_parameters(config)) {
    std::vector<float> t(static_cast<size_t>(spec.elements()), 0.0f);
    switch (spec.init) {
      case Init::Matrix: {
        const float bound = 1.0f / std::sqrt(static_cast<float>(spec.shape[0]));
        for (float& v : t) v = uniform(bound);
        break;
      }
      case Init::Position:
        for (float& v : t) v = uniform(0.02f * std::sqrt(3.0f));
        break;
      case Init::Ones:
        std::fill(t.begin(), t.end(), 1.0f);
        break;
      case Init::Zeros:
        break;
    }
    weights.tensors.push_back(std::move(t));
  }
  return weights;
}

std::string describe_head_file(const std::string& path) {
  const HeadFile head = read_head_file(path);
  const HeadConfig& c = head.config;
  std::ostringstream out;
  int64_t all = 0;
  for (const auto& spec : head_parameters(c)) all += spec.elements();
  const int64_t trainable = trainable_parameter_count(c);
  out << "stop head: " << path << "\n";
  out << "  kind: " << kind_name(c.kind) << " (loss " << loss_name(c.loss);
  if (c.loss == Loss::AsymmetricMse) out << ", asymmetry " << c.asymmetry;
  out << ")\n  inputs:";
  if (c.reads_hidden())
    out << " hidden state of layer " << c.tap_layer << " (" << c.hidden_width << ")";
  if (c.reads_vision()) out << " vision tower mean (" << c.vision_width << ")";
  if (c.reads_instruction()) out << " instruction embedding (" << c.instruction_width << ")";
  out << "\n";
  if (c.kind == HeadKind::Latte) {
    const LatteShape& l = c.latte;
    out << "  latte: width " << l.width << ", " << l.layers << " pre-norm layers, " << l.heads
        << " heads, FFN " << l.ffn << ", buffer " << l.buffer << " decisions, moving average over "
        << l.average << "\n";
  } else {
    out << "  mlp: " << c.input_width();
    for (int w : c.mlp_widths) out << " -> " << w;
    out << " -> 1";
    if (c.kind == HeadKind::MlpFilm)
      out << " (FiLM: " << c.instruction_width << " -> 2 x " << c.vision_width << ")";
    out << "\n";
  }
  char size[128];
  std::snprintf(size, sizeof(size),
                "  parameters: %lld trained (%.2f MB as F32), %lld with the "
                "input statistics (%.2f MB)\n",
                static_cast<long long>(trainable), static_cast<double>(trainable) * 4 / 1e6,
                static_cast<long long>(all), static_cast<double>(all) * 4 / 1e6);
  out << size;
  out << "  trigger: threshold " << c.trigger.threshold << ", margin " << c.trigger.margin
      << ", min_steps " << c.trigger.min_steps << " (" << c.trigger_tuning << ")\n";
  out << "  backbone: " << (c.backbone_llm.empty() ? "(none recorded)" : c.backbone_llm);
  if (!c.backbone_llm_sha256.empty()) out << " sha256 " << c.backbone_llm_sha256.substr(0, 16);
  if (!c.backbone_vision.empty()) out << " + " << c.backbone_vision;
  if (!c.backbone_vision_sha256.empty())
    out << " sha256 " << c.backbone_vision_sha256.substr(0, 16);
  out << "\n  training: " << c.training << "\n";
  return out.str();
}

}  // namespace edgevln::stop
