#include "model/synth.h"

#include <edgevln/edgevln.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <utility>
#include <vector>

#include "common/splitmix64.h"
#include "common/strings.h"
#include "gguf.h"
#include "model/backbone-format.h"
#include "model/gguf-file.h"
#include "model/gguf-writer.h"
#include "model/tensor-encode.h"
#include "model/tokenizer-copy.h"

namespace edgevln::model {

namespace {

using VisionInit = SynthOptions::VisionInit;

struct LlmShape {
  uint32_t layers, embd, ff, heads, kv_heads, vocab;
};
struct VisionShape {
  uint32_t image, patch, width, ff, heads, layers_stored, feature_layer, projector_dim;
};
struct Preset {
  LlmShape llm;
  VisionShape vision;
};

Preset find_preset(const std::string& name) {
  // Widths are multiples of 256 so that every ggml type, K-quants included, fits the FFN rows.
  if (name == "tiny") return {{4, 256, 512, 4, 2, 152064}, {112, 14, 64, 128, 2, 3, 2, 256}};
  // Small enough for the trainer's gradient checks and overfit tests (src/train).
  if (name == "micro") return {{2, 64, 128, 4, 2, 152064}, {42, 14, 32, 64, 2, 2, 2, 64}};
  if (name == "parity-small") return {{2, 256, 512, 4, 2, 152064}, {42, 14, 32, 64, 2, 2, 2, 256}};
  if (name == "parity-384") return {{2, 256, 512, 4, 2, 152064}, {384, 14, 64, 96, 4, 3, 2, 256}};
  if (name == "streamvln-8b")
    return {{28, 3584, 18944, 28, 4, 152064}, {384, 14, 1152, 4304, 16, 26, 26, 3584}};
  throw Error("synth: unknown preset '" + name +
              "' (expected tiny, micro, parity-small, parity-384 or streamvln-8b)");
}

// Deterministic across machines and standard libraries: SplitMix64 seeded per tensor name.
class TensorRng {
 public:
  TensorRng(uint64_t seed, const std::string& name) : state_(seed ^ 0x9E3779B97F4A7C15ull) {
    for (unsigned char c : name) state_ = (state_ ^ c) * 0x100000001B3ull;
  }
  float uniform_symmetric() {  // in [-1, 1)
    const uint64_t z = splitmix64(&state_);
    return static_cast<float>(static_cast<double>(z >> 11) * 0x1.0p-52 - 1.0);
  }

 private:
  uint64_t state_;
};

enum class Init { Ones, Zeros, Uniform, Explicit };

struct TensorPlan {
  std::string name;
  ggml_type type;
  std::vector<int64_t> shape;
  Init init;
  float stddev;
  std::function<float(int64_t)> value = {};  // Explicit: the element at this flat index
  // Uniform: the elements this gives a value for are written with it instead of their draw;
  // every element still draws, so the others equal the plain init's.
  std::function<std::optional<float>(int64_t)> fixed = {};
};

void write_tensors(GgufWriter& writer, const std::vector<TensorPlan>& plan, uint64_t seed,
                   const ProgressFn& progress) {
  for (const auto& t : plan) writer.declare_tensor(t.name, t.type, t.shape);
  writer.write_header();
  size_t done = 0;
  for (const auto& t : plan) {
    const int64_t n_per_row = t.shape[0];
    int64_t nrows = 1;
    for (size_t i = 1; i < t.shape.size(); ++i) nrows *= t.shape[i];
    TensorRng rng(seed, t.name);
    const float amplitude = t.stddev * std::sqrt(3.0f);  // uniform with the requested std
    // Bounded chunks keep peak memory near 64 MB whatever the tensor's size.
    const int64_t chunk_rows = std::max<int64_t>(1, (int64_t(16) << 20) / n_per_row);
    std::vector<float> rows;
    writer.begin_tensor(t.name);
    for (int64_t r0 = 0; r0 < nrows; r0 += chunk_rows) {
      const int64_t n = std::min(chunk_rows, nrows - r0);
      rows.resize(static_cast<size_t>(n * n_per_row));
      for (size_t i = 0; i < rows.size(); ++i) {
        const int64_t at = r0 * n_per_row + static_cast<int64_t>(i);
        rows[i] = t.init == Init::Ones       ? 1.0f
                  : t.init == Init::Zeros    ? 0.0f
                  : t.init == Init::Explicit ? t.value(at)
                                             : amplitude * rng.uniform_symmetric();
        if (t.fixed)
          if (const auto v = t.fixed(at)) rows[i] = *v;
      }
      const auto bytes = encode_rows(t.type, rows.data(), n, n_per_row);
      writer.write_tensor_part(bytes.data(), bytes.size());
    }
    writer.end_tensor();
    if (progress) progress(t.name, ++done, plan.size());
  }
  writer.finish();
}

// The trailing version changes when a part's keys do (vision v2: mtmd's use_gelu and
// feature_layer), so that older files are rewritten rather than reused.
std::string recipe(const SynthOptions& o, const std::string& part) {
  return part + ";preset=" + o.preset + ";seed=" + std::to_string(o.seed) +
         ";ffn=" + ggml_type_name(o.ffn_type) + ";weights=" + ggml_type_name(o.weight_type) +
         ";layers=" + std::to_string(o.llm_layers) +
         ";vision_layers=" + std::to_string(o.vision_layers) + (o.tied_output ? ";tied" : "") +
         (part != "llm" && o.vision_image_size ? ";image=" + std::to_string(o.vision_image_size)
                                               : "") +
         (part == "llm" && o.llm_init_std != 0.02f ? ";std=" + std::to_string(o.llm_init_std)
                                                   : "") +
         (part == "llm" && o.llm_local_heads ? ";local_heads" : "") +
         (part != "llm" && o.vision_position_std != 0.5f && o.vision_init == VisionInit::Random
              ? ";position_std=" + std::to_string(o.vision_position_std)
              : "") +
         (part != "llm" && o.vision_init == VisionInit::Structured ? ";structured" : "") +
         (part != "llm" && o.vision_init == VisionInit::Located ? ";located" : "") +
         (part == "llm" ? ";v1" : ";v2");
}

bool has_recipe(const std::string& path, const std::string& wanted) {
  if (!std::filesystem::exists(path)) return false;
  try {
    GgufFile file(path);
    return file.get_string_or("edgevln.synth.recipe", "") == wanted;
  } catch (const Error&) {
    return false;
  }
}

LlmConfig llm_config(const LlmShape& s) {
  LlmConfig c;
  c.n_layer = s.layers;
  c.n_embd = s.embd;
  c.n_ff = s.ff;
  c.n_head = s.heads;
  c.n_head_kv = s.kv_heads;
  c.n_vocab = s.vocab;
  c.n_ctx_train = 32768;
  c.rms_eps = 1e-6f;
  c.rope_theta = 1e6f;
  return c;
}

// Stores layers_stored tower layers and runs feature_layer of them (tiny: 3 and 2, so the
// reader's layer drop is exercised); the projector is square at projector_dim.
VisionConfig vision_config(const VisionShape& s) {
  VisionConfig c;
  c.image_size = s.image;
  c.patch_size = s.patch;
  c.width = s.width;
  c.n_ff = s.ff;
  c.n_head = s.heads;
  c.n_layer_stored = s.layers_stored;
  c.feature_layer = s.feature_layer;
  c.layer_norm_eps = 1e-6f;
  c.projector_hidden = s.projector_dim;
  c.projection_dim = s.projector_dim;
  c.pooled_grid = c.default_pooled_grid();
  return c;
}

// Local heads. Qwen2 rotates query and key dimension pairs (i, i + d/2) of a head by
// position x angle theta_i = base^(-2i/d) (NeoX layout) after adding the biases. With the
// weights of pair i zero and biases (b, 0) in it, for the query and the key, every query-key
// logit gains (b^2 / sqrt(d)) cos(theta_i * distance), whatever the tokens. The pair is the
// fastest whose cosine still falls over the reach, kLocalReachFrames frames' tokens (three
// times a window's 8 memory and 8 call frames, text included), so the prior does not come back
// inside a window; then A cos(theta_i x) ~ A - A theta_i^2 x^2 / 2, a Gaussian weighting of
// width 1 / (theta_i sqrt(A)) = kLocalSpan positions in distance x. Training may grow the
// pair's weights back.
constexpr double kLocalSpan = 20, kLocalReachFrames = 48;

void make_local_heads(std::vector<TensorPlan>& plan, const LlmShape& s, double rope_theta,
                      uint32_t tokens_per_frame) {
  const int64_t e = s.embd, d = e / s.heads, group = s.heads / s.kv_heads;
  const double reach = kLocalReachFrames * tokens_per_frame, pi = std::acos(-1.0);
  auto angle = [&](int64_t i) {
    return std::pow(rope_theta, -2.0 * static_cast<double>(i) / static_cast<double>(d));
  };
  int64_t pair = 0;
  while (pair < d / 2 && pi / angle(pair) < reach) ++pair;
  if (pair == d / 2)
    throw Error("synth: --llm-local-heads: no RoPE pair of head width " + std::to_string(d) +
                " at base " + std::to_string(rope_theta) + " turns slowly enough for " +
                std::to_string(static_cast<int64_t>(reach)) + " positions");
  const double amplitude = 1.0 / std::pow(angle(pair) * kLocalSpan, 2);
  const auto b = static_cast<float>(std::sqrt(amplitude * std::sqrt(static_cast<double>(d))));
  // Output row r of a projection: query heads [0, group) read KV head 0.
  auto in_pair = [=](int64_t r, int64_t heads) {
    return r < heads * d && (r % d == pair || r % d == pair + d / 2);
  };
  using Fixed = std::function<std::optional<float>(int64_t)>;
  auto bias = [=](int64_t heads) -> Fixed {
    return [=](int64_t r) -> std::optional<float> {
      if (!in_pair(r, heads)) return std::nullopt;
      return r % d == pair ? b : 0.0f;
    };
  };
  auto weight = [=](int64_t heads) -> Fixed {  // ggml layout [input, output]
    return [=](int64_t i) -> std::optional<float> {
      return in_pair(i / e, heads) ? std::optional<float>(0.0f) : std::nullopt;
    };
  };
  for (auto& t : plan) {
    if (ends_with(t.name, "attn_q.bias")) t.fixed = bias(group);
    if (ends_with(t.name, "attn_k.bias")) t.fixed = bias(1);
    if (ends_with(t.name, "attn_q.weight")) t.fixed = weight(group);
    if (ends_with(t.name, "attn_k.weight")) t.fixed = weight(1);
  }
}

// `tokens_per_frame`: the pooled tokens of the preset's vision, which set the local heads' reach.
void write_llm(const std::string& path, const LlmShape& s, const SynthOptions& o,
               uint32_t tokens_per_frame, const ProgressFn& progress) {
  GgufWriter writer(path);
  copy_qwen2_tokenizer(writer, required_vocab_path(o.vocab_path, "synth"), s.vocab);
  write_llm_config(writer, llm_config(s));
  writer.set_string("general.name", "edgevln-synth-" + o.preset);
  writer.set_string("edgevln.synth.recipe", recipe(o, "llm"));

  const int64_t e = s.embd, f = s.ff, v = s.vocab, kv = e / s.heads * s.kv_heads;
  const ggml_type w = o.weight_type;
  const float std_w = o.llm_init_std;
  std::vector<TensorPlan> plan = {{"token_embd.weight", w, {e, v}, Init::Uniform, std_w}};
  for (uint32_t l = 0; l < s.layers; ++l) {
    auto name = [&](const char* suffix) { return llm_layer_tensor(l, suffix); };
    plan.push_back({name("attn_norm.weight"), GGML_TYPE_F32, {e}, Init::Ones, 0});
    plan.push_back({name("attn_q.weight"), w, {e, e}, Init::Uniform, std_w});
    plan.push_back({name("attn_q.bias"), GGML_TYPE_F32, {e}, Init::Uniform, std_w});
    plan.push_back({name("attn_k.weight"), w, {e, kv}, Init::Uniform, std_w});
    plan.push_back({name("attn_k.bias"), GGML_TYPE_F32, {kv}, Init::Uniform, std_w});
    plan.push_back({name("attn_v.weight"), w, {e, kv}, Init::Uniform, std_w});
    plan.push_back({name("attn_v.bias"), GGML_TYPE_F32, {kv}, Init::Uniform, std_w});
    plan.push_back({name("attn_output.weight"), w, {e, e}, Init::Uniform, std_w});
    plan.push_back({name("ffn_norm.weight"), GGML_TYPE_F32, {e}, Init::Ones, 0});
    plan.push_back({name("ffn_gate.weight"), o.ffn_type, {e, f}, Init::Uniform, std_w});
    plan.push_back({name("ffn_up.weight"), o.ffn_type, {e, f}, Init::Uniform, std_w});
    plan.push_back({name("ffn_down.weight"), o.ffn_type, {f, e}, Init::Uniform, std_w});
  }
  plan.push_back({"output_norm.weight", GGML_TYPE_F32, {e}, Init::Ones, 0});
  if (!o.tied_output) plan.push_back({"output.weight", w, {e, v}, Init::Uniform, std_w});
  if (o.llm_local_heads) make_local_heads(plan, s, llm_config(s).rope_theta, tokens_per_frame);
  write_tensors(writer, plan, o.seed, progress);
}

std::vector<TensorPlan> random_tower_plan(const VisionShape& s, const VisionConfig& config,
                                          ggml_type t, float position_std) {
  const int64_t w = s.width, f = s.ff, p = s.patch, d = s.projector_dim, grid = config.patch_grid();
  auto fan_in = [](int64_t n) { return 1.0f / std::sqrt(static_cast<float>(n)); };
  std::vector<TensorPlan> plan = {
      {"v.patch_embd.weight", t, {p, p, 3, w}, Init::Uniform, fan_in(p * p * 3)},
      {"v.patch_embd.bias", GGML_TYPE_F32, {w}, Init::Uniform, 0.02f},
      {"v.position_embd.weight", t, {w, grid * grid}, Init::Uniform, position_std},
  };
  for (uint32_t l = 0; l < s.layers_stored; ++l) {
    auto name = [&](const char* suffix) { return vision_layer_tensor(l, suffix); };
    for (const char* proj : {"attn_q", "attn_k", "attn_v", "attn_out"}) {
      plan.push_back(
          {name((std::string(proj) + ".weight").c_str()), t, {w, w}, Init::Uniform, fan_in(w)});
      plan.push_back(
          {name((std::string(proj) + ".bias").c_str()), GGML_TYPE_F32, {w}, Init::Uniform, 0.02f});
    }
    for (const char* norm : {"ln1", "ln2"}) {
      plan.push_back(
          {name((std::string(norm) + ".weight").c_str()), GGML_TYPE_F32, {w}, Init::Uniform, 0.3f});
      plan.push_back(
          {name((std::string(norm) + ".bias").c_str()), GGML_TYPE_F32, {w}, Init::Uniform, 0.02f});
    }
    plan.push_back({name("ffn_up.weight"), t, {w, f}, Init::Uniform, fan_in(w)});
    plan.push_back({name("ffn_up.bias"), GGML_TYPE_F32, {f}, Init::Uniform, 0.02f});
    plan.push_back({name("ffn_down.weight"), t, {f, w}, Init::Uniform, fan_in(f)});
    plan.push_back({name("ffn_down.bias"), GGML_TYPE_F32, {w}, Init::Uniform, 0.02f});
  }
  plan.push_back({"mm.0.weight", t, {w, d}, Init::Uniform, fan_in(w)});
  plan.push_back({"mm.0.bias", GGML_TYPE_F32, {d}, Init::Uniform, 0.02f});
  plan.push_back({"mm.2.weight", t, {d, d}, Init::Uniform, fan_in(d)});
  plan.push_back({"mm.2.bias", GGML_TYPE_F32, {d}, Init::Uniform, 0.02f});
  return plan;
}

// The patch embedding of `features` DCT outputs (the rest zero): output o reads channel o % 3 at
// the (o / 3)-th frequency pair (u, v) in order of u + v, then u, scaled so that the DC term is
// the patch's mean normalised pixel. ggml layout [x, y, channel, output].
std::function<float(int64_t)> dct_patch_embedding(int64_t patch, int64_t features) {
  std::vector<std::pair<int, int>> frequencies;
  for (int sum = 0; static_cast<int64_t>(frequencies.size()) * 3 < features; ++sum)
    for (int u = 0; u <= sum; ++u) frequencies.push_back({u, sum - u});
  const double pi = std::acos(-1.0), size = static_cast<double>(patch);
  auto dct = [size, pi](int k, int x) {
    const double a = k == 0 ? std::sqrt(1.0 / size) : std::sqrt(2.0 / size);
    return a * std::cos(pi * (2 * x + 1) * k / (2.0 * size));
  };
  return [=](int64_t i) {
    const int64_t p = patch, x = i % p, y = i / p % p, c = i / (p * p) % 3, o = i / (p * p * 3);
    if (o >= features || o % 3 != c) return 0.0f;
    const auto [u, v] = frequencies[static_cast<size_t>(o / 3)];
    return static_cast<float>(dct(u, static_cast<int>(x)) * dct(v, static_cast<int>(y)) / size);
  };
}

// Both legible towers: the named tensors get their explicit values; of the rest, the blocks'
// outputs, every bias and the position embedding are zero (the blocks add nothing), and the
// blocks' layer-norm gains one. Attention and FFN input matrices keep their random values.
void make_legible(std::vector<TensorPlan>& plan,
                  const std::map<std::string, std::function<float(int64_t)>>& values) {
  for (auto& t : plan) {
    const std::string& n = t.name;
    if (const auto it = values.find(n); it != values.end()) {
      t.init = Init::Explicit, t.value = it->second;
    } else if (ends_with(n, ".bias") || n == "v.position_embd.weight" ||
               ends_with(n, "attn_out.weight") || ends_with(n, "ffn_down.weight")) {
      t.init = Init::Zeros;
    } else if (ends_with(n, "ln1.weight") || ends_with(n, "ln2.weight")) {
      t.init = Init::Ones;
    }
  }
}

// The random tower's features are a random nonlinear function of the whole frame (its
// attention mixes every patch into every token). The structured tower, the same tensors with
// other values, keeps the frame's layout legible instead: each patch token is the patch's
// lowest 2-D DCT frequencies per colour channel (scaled so that the DC term is the mean
// normalised pixel), every block adds nothing (zero output projections), and the projector
// passes the features through its GELU unchanged (GELU(x) - GELU(-x) = x) into a fixed random
// projection to projector_dim. So each pooled token describes the colour and coarse shading of
// its region of the image, linearly.
void make_structured(std::vector<TensorPlan>& plan, const VisionShape& s, uint64_t seed) {
  const int64_t w = s.width, p = s.patch, d = s.projector_dim;
  if (2 * w > d)
    throw Error("synth: the structured tower needs projector_dim >= 2 x width (" +
                std::to_string(d) + " < 2 x " + std::to_string(w) + ")");
  auto patch = dct_patch_embedding(p, w);
  auto expand = [w](int64_t i) {  // [w, d]: hidden j holds +x_j, hidden w + j holds -x_j
    const int64_t in = i % w, hidden = i / w;
    return hidden == in ? 1.0f : hidden == in + w ? -1.0f : 0.0f;
  };
  // [d, d]: output o = sum_j R[o][j] (h_j - h_{w+j}) = sum_j R[o][j] x_j, R uniform with
  // standard deviation 1/sqrt(w), so outputs keep the features' scale.
  auto random_projection = std::make_shared<std::vector<float>>(static_cast<size_t>(d * w));
  TensorRng rng(seed, "mm.2.weight");
  const float amplitude = std::sqrt(3.0f / static_cast<float>(w));
  for (auto& r : *random_projection) r = amplitude * rng.uniform_symmetric();
  auto project = [w, d, random_projection](int64_t i) {
    const int64_t hidden = i % d, o = i / d;
    if (hidden >= 2 * w) return 0.0f;
    const float r = (*random_projection)[static_cast<size_t>(o * w + hidden % w)];
    return hidden < w ? r : -r;
  };
  make_legible(plan,
               {{"v.patch_embd.weight", patch}, {"mm.0.weight", expand}, {"mm.2.weight", project}});
}

// The structured tower's tokens, averaged over a frame (as attention that does not yet prefer
// any position does), lose where each region was. The located tower keeps it: pooled token q
// (of the G x G grid) writes F = projector_dim / G^2 - 1 DCT features of its region into its own
// slot, row dimensions [q (F + 1), q (F + 1) + F), and a marker 1 into the slot's last
// dimension, zeros elsewhere. The tower gets q through its position embedding (a one-hot in
// dimensions [F, F + G^2) of the patches pooled into q); the projector's GELU gates the
// features by it: hidden q F + j = GELU(x_j + 2 B onehot_q - B) is x_j + B in its slot and 0
// elsewhere, hidden G^2 F + q = GELU(2 B onehot_q - B) is B or 0, and mm.2 takes their
// difference. B = 8 keeps both sides of the GELU within 1e-8 of linear and of zero for
// features within +-2. Pooling averages the 2 x 2 patches of each slot, all gated alike.
void make_located(std::vector<TensorPlan>& plan, const VisionShape& s, const VisionConfig& c) {
  const int64_t w = s.width, p = s.patch, d = s.projector_dim, grid = c.patch_grid();
  const int64_t out = c.pooled_grid, slots = out * out, slot_dim = d / slots,
                features = slot_dim - 1;
  if (features < 3 || features + slots > w || slots * features + slots > d || grid % out != 0)
    throw Error(
        "synth: the located tower needs width >= features + slots and projector_dim >= "
        "slots x (features + 1), with at least 3 features per slot");
  constexpr float kGate = 8.0f;
  auto patch = dct_patch_embedding(p, features);
  auto slot_of_patch = [grid, out](int64_t patch_index) {
    const int64_t r = patch_index / grid, col = patch_index % grid, step = grid / out;
    return (r / step) * out + col / step;
  };
  auto position = [=](int64_t i) {  // [w, grid^2]: one-hot of the patch's slot
    const int64_t dim = i % w, patch_index = i / w;
    return dim == features + slot_of_patch(patch_index) ? 1.0f : 0.0f;
  };
  auto expand = [=](int64_t i) {  // [w, d]: input dim i % w into hidden i / w
    const int64_t in = i % w, hidden = i / w;
    if (hidden < slots * features) {
      const int64_t q = hidden / features, j = hidden % features;
      return in == j ? 1.0f : in == features + q ? 2 * kGate : 0.0f;
    }
    if (hidden < slots * features + slots)
      return in == features + (hidden - slots * features) ? 2 * kGate : 0.0f;
    return 0.0f;
  };
  auto expand_bias = [=](int64_t hidden) {
    return hidden < slots * features + slots ? -kGate : 0.0f;
  };
  auto project = [=](int64_t i) {  // [d, d]: hidden i % d into output i / d
    const int64_t hidden = i % d, o = i / d, q = o / slot_dim, j = o % slot_dim;
    if (q >= slots) return 0.0f;
    const int64_t gate = slots * features + q;
    if (j == features) return hidden == gate ? 1.0f / kGate : 0.0f;  // the slot's marker
    if (hidden == q * features + j) return 1.0f;
    return hidden == gate ? -1.0f : 0.0f;
  };
  make_legible(plan, {{"v.patch_embd.weight", patch},
                      {"v.position_embd.weight", position},
                      {"mm.0.weight", expand},
                      {"mm.0.bias", expand_bias},
                      {"mm.2.weight", project}});
}

void write_vision(const std::string& path, const VisionShape& s, const SynthOptions& o,
                  const ProgressFn& progress) {
  GgufWriter writer(path);
  const VisionConfig config = vision_config(s);
  write_vision_config(writer, config);
  writer.set_string("general.name", "edgevln-synth-" + o.preset + "-vision");
  writer.set_string("edgevln.synth.recipe", recipe(o, "vision"));
  auto plan = random_tower_plan(s, config, o.weight_type, o.vision_position_std);
  if (o.vision_init == VisionInit::Structured) make_structured(plan, s, o.seed + 1);
  if (o.vision_init == VisionInit::Located) make_located(plan, s, config);
  write_tensors(writer, plan, o.seed + 1, progress);
}

}  // namespace

SynthResult synthesize_backbone(const SynthOptions& options, const ProgressFn& progress) {
  if (options.out_dir.empty()) throw Error("synth: --out DIR is required");
  Preset preset = find_preset(options.preset);
  if (options.llm_layers) preset.llm.layers = options.llm_layers;
  if (options.vision_layers) {
    preset.vision.layers_stored = options.vision_layers;
    preset.vision.feature_layer = options.vision_layers;
  }
  if (options.vision_image_size) {
    if (options.vision_init != SynthOptions::VisionInit::Random)
      throw Error("synth: --vision-image-size applies to the random tower only");
    if (options.vision_image_size < preset.vision.patch)
      throw Error("synth: --vision-image-size " + std::to_string(options.vision_image_size) +
                  " is smaller than one patch (" + std::to_string(preset.vision.patch) + ")");
    preset.vision.image = options.vision_image_size;
  }
  std::filesystem::create_directories(options.out_dir);
  SynthResult result;
  result.llm_path = (std::filesystem::path(options.out_dir) / "llm.gguf").string();
  result.vision_path = (std::filesystem::path(options.out_dir) / "vision.gguf").string();
  const bool llm_ok = !options.write_llm || has_recipe(result.llm_path, recipe(options, "llm"));
  const bool vision_ok =
      !options.write_vision || has_recipe(result.vision_path, recipe(options, "vision"));
  result.reused = llm_ok && vision_ok;
  if (!llm_ok)
    write_llm(result.llm_path, preset.llm, options, vision_config(preset.vision).tokens_per_frame(),
              progress);
  if (!vision_ok) write_vision(result.vision_path, preset.vision, options, progress);
  return result;
}

}  // namespace edgevln::model
