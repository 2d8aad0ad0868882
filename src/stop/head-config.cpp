#include "stop/head-config.h"

#include <cmath>

namespace edgevln::stop {

namespace {

constexpr int kMaxWidth = 1 << 16;

void require(bool ok, const std::string& where, const std::string& field, const std::string& found,
             const std::string& expected) {
  if (!ok) throw Error(where + ": " + field + ": found " + found + ", expected " + expected);
}

std::string str(int v) {
  return std::to_string(v);
}

}  // namespace

const char* kind_name(HeadKind kind) {
  switch (kind) {
    case HeadKind::MlpVision:
      return "mlp-vision";
    case HeadKind::MlpConcat:
      return "mlp-concat";
    case HeadKind::MlpFilm:
      return "mlp-film";
    case HeadKind::MlpHidden:
      return "mlp-hidden";
    case HeadKind::Latte:
      return "latte";
  }
  return "?";
}

HeadKind parse_kind(const std::string& name, const std::string& where) {
  for (HeadKind k : {HeadKind::MlpVision, HeadKind::MlpConcat, HeadKind::MlpFilm,
                     HeadKind::MlpHidden, HeadKind::Latte})
    if (name == kind_name(k)) return k;
  throw Error(where + ": found '" + name + "', expected " + kKindNames);
}

const char* loss_name(Loss loss) {
  return loss == Loss::Mse ? "mse" : "asymmetric-mse";
}

Loss parse_loss(const std::string& name, const std::string& where) {
  if (name == "mse") return Loss::Mse;
  if (name == "asymmetric-mse") return Loss::AsymmetricMse;
  throw Error(where + ": found '" + name + "', expected mse | asymmetric-mse");
}

int HeadConfig::input_width() const {
  switch (kind) {
    case HeadKind::MlpVision:
    case HeadKind::MlpFilm:
      return vision_width;
    case HeadKind::MlpConcat:
      return vision_width + instruction_width;
    case HeadKind::MlpHidden:
    case HeadKind::Latte:
      return hidden_width;
  }
  return 0;
}

HeadConfig default_head_config(HeadKind kind, int llm_width, int tower_width, int tap_layer) {
  HeadConfig c;
  c.kind = kind;
  if (c.reads_hidden()) {
    c.hidden_width = llm_width;
    c.tap_layer = tap_layer;
  }
  if (c.reads_vision()) c.vision_width = tower_width;
  if (c.reads_instruction()) c.instruction_width = llm_width;
  return c;
}

void validate_head_config(const HeadConfig& c, const std::string& where) {
  const auto width_ok = [](int w) { return w >= 1 && w <= kMaxWidth; };
  require(!c.reads_hidden() || width_ok(c.hidden_width), where, "hidden_width", str(c.hidden_width),
          "1.." + str(kMaxWidth) + " for a " + kind_name(c.kind) + " head");
  require(c.reads_hidden() ? c.tap_layer >= 1 : c.tap_layer == -1, where, "tap_layer",
          str(c.tap_layer),
          c.reads_hidden() ? std::string(">= 1")
                           : std::string("-1 (a head that reads no hidden state)"));
  require(!c.reads_vision() || width_ok(c.vision_width), where, "vision_width", str(c.vision_width),
          "1.." + str(kMaxWidth) + " for a " + kind_name(c.kind) + " head");
  require(!c.reads_instruction() || width_ok(c.instruction_width), where, "instruction_width",
          str(c.instruction_width),
          "1.." + str(kMaxWidth) + " for a " + kind_name(c.kind) + " head");
  require(c.reads_hidden() || c.hidden_width == 0, where, "hidden_width", str(c.hidden_width),
          std::string("0 for a ") + kind_name(c.kind) + " head");
  require(c.reads_vision() || c.vision_width == 0, where, "vision_width", str(c.vision_width),
          std::string("0 for a ") + kind_name(c.kind) + " head");
  require(c.reads_instruction() || c.instruction_width == 0, where, "instruction_width",
          str(c.instruction_width), std::string("0 for a ") + kind_name(c.kind) + " head");
  if (c.kind != HeadKind::Latte) {
    require(!c.mlp_widths.empty() && c.mlp_widths.size() <= 8, where, "mlp_widths",
            str(static_cast<int>(c.mlp_widths.size())) + " layers", "1..8");
    for (int w : c.mlp_widths)
      require(width_ok(w), where, "mlp_widths", str(w), "1.." + str(kMaxWidth));
  } else {
    const LatteShape& l = c.latte;
    require(width_ok(l.width), where, "latte.width", str(l.width), "1.." + str(kMaxWidth));
    require(l.layers >= 1 && l.layers <= 16, where, "latte.layers", str(l.layers), "1..16");
    require(l.heads >= 1 && l.width % l.heads == 0, where, "latte.heads", str(l.heads),
            "a divisor of latte.width " + str(l.width));
    require(width_ok(l.ffn), where, "latte.ffn", str(l.ffn), "1.." + str(kMaxWidth));
    require(l.buffer >= 1 && l.buffer <= 4096, where, "latte.buffer", str(l.buffer), "1..4096");
    require(l.average >= 1 && l.average <= l.buffer, where, "latte.average", str(l.average),
            "1..latte.buffer");
  }
  require(std::isfinite(c.layer_norm_eps) && c.layer_norm_eps > 0, where, "layer_norm_epsilon",
          std::to_string(c.layer_norm_eps), "a finite value > 0");
  require(std::isfinite(c.asymmetry) && c.asymmetry >= 1, where, "asymmetry",
          std::to_string(c.asymmetry), "a finite value >= 1");
  const StopTrigger& t = c.trigger;
  require(std::isfinite(t.threshold) && t.threshold >= 0 && t.threshold <= 1, where,
          "trigger.threshold", std::to_string(t.threshold), "0..1");
  require(std::isfinite(t.margin) && t.margin >= 0 && t.margin <= 1, where, "trigger.margin",
          std::to_string(t.margin), "0..1");
  require(t.min_steps >= 0, where, "trigger.min_steps", str(t.min_steps), ">= 0");
}

namespace {

// Widths of 0 (and tap layer -1) are inputs the head does not read.
void check_widths(const std::string& where, int hidden, int tap_layer, int vision, int instruction,
                  int llm_width, int llm_layers, int tower_width) {
  const auto mismatch = [&](const char* field, int found, const std::string& expected) {
    throw Error(where + ": edgevln.stop_head." + field + ": found " + std::to_string(found) +
                ", expected " + expected);
  };
  if (hidden > 0 && hidden != llm_width)
    mismatch("hidden_width", hidden, std::to_string(llm_width) + " (the LLM's embedding_length)");
  if (hidden > 0 && tap_layer > llm_layers - 1)
    mismatch("tap_layer", tap_layer,
             "1.." + std::to_string(llm_layers - 1) + " (the LLM has " +
                 std::to_string(llm_layers) + " layers)");
  if (vision > 0 && vision != tower_width)
    mismatch("vision_width", vision,
             std::to_string(tower_width) + " (the vision tower's embedding_length)");
  if (instruction > 0 && instruction != llm_width)
    mismatch("instruction_width", instruction,
             std::to_string(llm_width) + " (the LLM's embedding_length)");
}

}  // namespace

void check_head_fits(const HeadConfig& c, const std::string& where, int llm_width, int llm_layers,
                     int tower_width) {
  check_widths(where, c.reads_hidden() ? c.hidden_width : 0, c.tap_layer,
               c.reads_vision() ? c.vision_width : 0,
               c.reads_instruction() ? c.instruction_width : 0, llm_width, llm_layers, tower_width);
}

void check_head_fits(const StopHead& h, const std::string& where, int llm_width, int llm_layers,
                     int tower_width) {
  check_widths(where, h.hidden_width(), h.tap_layer(), h.vision_width(), h.instruction_width(),
               llm_width, llm_layers, tower_width);
}

std::vector<InputGroup> input_groups(const HeadConfig& c) {
  std::vector<InputGroup> groups;
  if (c.reads_hidden()) groups.push_back(InputGroup::Hidden);
  if (c.reads_vision()) groups.push_back(InputGroup::Vision);
  if (c.reads_instruction()) groups.push_back(InputGroup::Instruction);
  return groups;
}

const char* group_name(InputGroup group) {
  switch (group) {
    case InputGroup::Hidden:
      return "hidden";
    case InputGroup::Vision:
      return "vision";
    case InputGroup::Instruction:
      return "instruction";
  }
  return "?";
}

int group_width(const HeadConfig& c, InputGroup group) {
  switch (group) {
    case InputGroup::Hidden:
      return c.hidden_width;
    case InputGroup::Vision:
      return c.vision_width;
    case InputGroup::Instruction:
      return c.instruction_width;
  }
  return 0;
}

int64_t ParameterSpec::elements() const {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  return n;
}

std::vector<ParameterSpec> head_parameters(const HeadConfig& c) {
  using Init = ParameterSpec::Init;
  std::vector<ParameterSpec> p;
  for (InputGroup g : input_groups(c)) {
    const std::string base = std::string("norm.") + group_name(g);
    p.push_back({base + ".mean", {group_width(c, g)}, Init::Zeros, false});
    p.push_back({base + ".scale", {group_width(c, g)}, Init::Ones, false});
  }
  const auto linear = [&](const std::string& name, int64_t in, int64_t out) {
    p.push_back({name + ".weight", {in, out}, Init::Matrix, true});
    p.push_back({name + ".bias", {out}, Init::Zeros, true});
  };
  const auto norm = [&](const std::string& name, int64_t width) {
    p.push_back({name + ".weight", {width}, Init::Ones, true});
    p.push_back({name + ".bias", {width}, Init::Zeros, true});
  };
  if (c.kind == HeadKind::Latte) {
    const LatteShape& l = c.latte;
    linear("latte.in", c.hidden_width, l.width);
    p.push_back({"latte.pos", {l.width, l.buffer}, Init::Position, true});
    for (int b = 0; b < l.layers; ++b) {
      const std::string blk = "latte.blk." + std::to_string(b);
      norm(blk + ".ln1", l.width);
      linear(blk + ".attn_qkv", l.width, 3 * static_cast<int64_t>(l.width));
      linear(blk + ".attn_out", l.width, l.width);
      norm(blk + ".ln2", l.width);
      linear(blk + ".ffn_up", l.width, l.ffn);
      linear(blk + ".ffn_down", l.ffn, l.width);
    }
    norm("latte.out_norm", l.width);
    linear("latte.out", l.width, 1);
    return p;
  }
  if (c.kind == HeadKind::MlpFilm) linear("film", c.instruction_width, 2 * int64_t{c.vision_width});
  int64_t in = c.input_width();
  for (size_t i = 0; i <= c.mlp_widths.size(); ++i) {
    const int64_t out = i < c.mlp_widths.size() ? c.mlp_widths[i] : 1;
    linear("mlp." + std::to_string(i), in, out);
    in = out;
  }
  return p;
}

int64_t trainable_parameter_count(const HeadConfig& c) {
  int64_t n = 0;
  for (const auto& spec : head_parameters(c))
    if (spec.trainable) n += spec.elements();
  return n;
}

}  // namespace edgevln::stop
