// The vision GGUF on ggml: weights loaded once, the graph built and allocated once, then
// each frame only sets the input and computes.
#include <edgevln/edgevln.h>

#include "common/elapsed.h"

#include <cmath>

#include "common/thread-count.h"
#include "ggml-alloc.h"
#include "ggml-backend.h"
#include "ggml-cpu.h"
#include "model/backbone-format.h"
#include "model/gguf-file.h"
#include "vision/pooling.h"
#include "vision/preprocess.h"

namespace edgevln::vision {

namespace {

struct Layer {
  ggml_tensor *q_w, *q_b, *k_w, *k_b, *v_w, *v_b, *o_w, *o_b;
  ggml_tensor *ln1_w, *ln1_b, *ln2_w, *ln2_b, *up_w, *up_b, *down_w, *down_b;
};

class GgmlVisionEncoder final : public VisionEncoder {
 public:
  GgmlVisionEncoder(const std::string& path, const RuntimeOptions& options);
  ~GgmlVisionEncoder() override;

  int image_size() const override { return static_cast<int>(config_.image_size); }
  int tokens_per_frame() const override { return static_cast<int>(config_.tokens_per_frame()); }
  int embedding_dim() const override { return static_cast<int>(config_.projection_dim); }
  int tower_width() const override { return static_cast<int>(config_.width); }
  int feature_layer() const override { return static_cast<int>(config_.feature_layer); }
  std::vector<float> encode(const Image& image, VisionTiming* timing,
                            std::vector<float>* tower_mean, std::vector<float>* tower_features,
                            int features_layer) override;

 private:
  void load_weights(const model::GgufFile& file);
  void release_graph();
  void release();
  // The graph whose tower_features_ is the hidden state entering layer `features_layer`.
  void build_graph(uint32_t features_layer);
  ggml_tensor* gelu(ggml_context* ctx, ggml_tensor* x, const std::string& form) const;
  ggml_tensor* layer_norm(ggml_context* ctx, ggml_tensor* x, ggml_tensor* w, ggml_tensor* b) const;

  model::VisionConfig config_;
  int threads_ = 1;
  ggml_backend_t backend_ = nullptr;
  ggml_context* weights_ctx_ = nullptr;
  ggml_backend_buffer_t weights_buffer_ = nullptr;
  ggml_context* graph_ctx_ = nullptr;
  ggml_gallocr_t allocator_ = nullptr;
  ggml_cgraph* graph_ = nullptr;
  ggml_tensor* input_ = nullptr;
  ggml_tensor* output_ = nullptr;
  ggml_tensor* tower_mean_ = nullptr;
  ggml_tensor* tower_features_ = nullptr;
  uint32_t features_layer_ = 0;  // whose input tower_features_ is

  ggml_tensor *patch_w_ = nullptr, *patch_b_ = nullptr, *position_ = nullptr;
  ggml_tensor *mm0_w_ = nullptr, *mm0_b_ = nullptr, *mm2_w_ = nullptr, *mm2_b_ = nullptr;
  ggml_tensor* pooling_ = nullptr;
  std::vector<Layer> layers_;
};

GgmlVisionEncoder::GgmlVisionEncoder(const std::string& path, const RuntimeOptions& options) {
  model::GgufFile file(path);
  config_ = model::read_vision_config(file);
  threads_ = resolve_thread_count(options.threads);
  if (options.vision_gpu)
    backend_ = ggml_backend_init_by_type(GGML_BACKEND_DEVICE_TYPE_GPU, nullptr);
  if (!backend_) backend_ = ggml_backend_cpu_init();
  if (!backend_) throw Error(path + ": cannot initialise a ggml backend for the vision tower");
  if (ggml_backend_is_cpu(backend_)) ggml_backend_cpu_set_n_threads(backend_, threads_);
  try {
    load_weights(file);
    build_graph(config_.feature_layer);
  } catch (...) {
    release();  // a throwing constructor runs no destructor
    throw;
  }
}

GgmlVisionEncoder::~GgmlVisionEncoder() {
  release();
}

void GgmlVisionEncoder::release_graph() {
  if (allocator_) ggml_gallocr_free(allocator_);
  if (graph_ctx_) ggml_free(graph_ctx_);
  allocator_ = nullptr;
  graph_ctx_ = nullptr;
  graph_ = nullptr;
}

void GgmlVisionEncoder::release() {
  release_graph();
  if (weights_buffer_) ggml_backend_buffer_free(weights_buffer_);
  if (weights_ctx_) ggml_free(weights_ctx_);
  if (backend_) ggml_backend_free(backend_);
  weights_buffer_ = nullptr;
  weights_ctx_ = nullptr;
  backend_ = nullptr;
}

// Vectors added or multiplied elementwise may be stored at 16 bits; ggml's CPU binary ops want
// both sides F32.
ggml_tensor* f32(ggml_context* ctx, ggml_tensor* t) {
  return t->type == GGML_TYPE_F32 ? t : ggml_cast(ctx, t, GGML_TYPE_F32);
}

void GgmlVisionEncoder::load_weights(const model::GgufFile& file) {
  const size_t count = 8 + 16 * static_cast<size_t>(config_.feature_layer);
  ggml_init_params params = {ggml_tensor_overhead() * count, nullptr, true};
  weights_ctx_ = ggml_init(params);
  std::vector<std::pair<ggml_tensor*, const model::TensorInfo*>> from_file;
  auto take = [&](const std::string& name) {
    const model::TensorInfo* info = file.find_tensor(name);
    if (!info) throw Error(file.path() + ": missing tensor '" + name + "'");
    int64_t ne[GGML_MAX_DIMS] = {1, 1, 1, 1};
    for (size_t i = 0; i < info->shape.size(); ++i) ne[i] = info->shape[i];
    ggml_tensor* t = ggml_new_tensor(weights_ctx_, info->type, 4, ne);
    ggml_set_name(t, name.c_str());
    from_file.emplace_back(t, info);
    return t;
  };
  patch_w_ = take("v.patch_embd.weight");
  patch_b_ = take("v.patch_embd.bias");
  position_ = take("v.position_embd.weight");
  for (uint32_t l = 0; l < config_.feature_layer; ++l) {
    auto name = [&](const char* suffix) { return model::vision_layer_tensor(l, suffix); };
    layers_.push_back(
        {take(name("attn_q.weight")), take(name("attn_q.bias")), take(name("attn_k.weight")),
         take(name("attn_k.bias")), take(name("attn_v.weight")), take(name("attn_v.bias")),
         take(name("attn_out.weight")), take(name("attn_out.bias")), take(name("ln1.weight")),
         take(name("ln1.bias")), take(name("ln2.weight")), take(name("ln2.bias")),
         take(name("ffn_up.weight")), take(name("ffn_up.bias")), take(name("ffn_down.weight")),
         take(name("ffn_down.bias"))});
  }
  mm0_w_ = take("mm.0.weight");
  mm0_b_ = take("mm.0.bias");
  mm2_w_ = take("mm.2.weight");
  mm2_b_ = take("mm.2.bias");
  const int64_t grid = config_.patch_grid(), out = config_.pooled_grid;
  pooling_ = ggml_new_tensor_2d(weights_ctx_, GGML_TYPE_F32, grid * grid, out * out);
  ggml_set_name(pooling_, "edgevln.pooling");

  weights_buffer_ = ggml_backend_alloc_ctx_tensors(weights_ctx_, backend_);
  if (!weights_buffer_) throw Error(file.path() + ": cannot allocate the vision weights");
  ggml_backend_buffer_set_usage(weights_buffer_, GGML_BACKEND_BUFFER_USAGE_WEIGHTS);
  std::vector<uint8_t> staging;
  for (auto& [tensor, info] : from_file) {
    staging.resize(info->bytes);
    file.read_tensor_data(*info, staging.data());
    ggml_backend_tensor_set(tensor, staging.data(), 0, info->bytes);
  }
  const auto weights = bilinear_pooling_weights(static_cast<int>(grid), static_cast<int>(out));
  ggml_backend_tensor_set(pooling_, weights.data(), 0, weights.size() * sizeof(float));
}

ggml_tensor* GgmlVisionEncoder::layer_norm(ggml_context* ctx, ggml_tensor* x, ggml_tensor* w,
                                           ggml_tensor* b) const {
  return ggml_add(ctx, ggml_mul(ctx, ggml_norm(ctx, x, config_.layer_norm_eps), f32(ctx, w)),
                  f32(ctx, b));
}

ggml_tensor* GgmlVisionEncoder::gelu(ggml_context* ctx, ggml_tensor* x,
                                     const std::string& form) const {
  if (form == "erf") return ggml_gelu_erf(ctx, x);
  // ggml's CPU ggml_gelu reads an fp16 table; composing the tanh formula keeps F32 precision.
  const float c = std::sqrt(2.0f / static_cast<float>(M_PI));
  ggml_tensor* cubic = ggml_mul(ctx, x, ggml_scale_bias(ctx, ggml_sqr(ctx, x), 0.044715f, 1.0f));
  ggml_tensor* t = ggml_tanh(ctx, ggml_scale(ctx, cubic, c));
  return ggml_mul(ctx, x, ggml_scale_bias(ctx, t, 0.5f, 0.5f));
}

void GgmlVisionEncoder::build_graph(uint32_t features_layer) {
  const size_t nodes = 64 + 40 * layers_.size();
  ggml_init_params params = {
      ggml_tensor_overhead() * nodes + ggml_graph_overhead_custom(nodes, false), nullptr, true};
  graph_ctx_ = ggml_init(params);
  ggml_context* ctx = graph_ctx_;
  const int64_t size = config_.image_size, grid = config_.patch_grid(), tokens = grid * grid;
  const int64_t width = config_.width, heads = config_.n_head, head_dim = width / heads;

  input_ = ggml_new_tensor_4d(ctx, GGML_TYPE_F32, size, size, 3, 1);
  ggml_set_name(input_, "image");
  ggml_set_input(input_);

  const int p = static_cast<int>(config_.patch_size);
  ggml_tensor* x = ggml_conv_2d(ctx, patch_w_, input_, p, p, 0, 0, 1, 1);  // [g, g, width]
  x = ggml_cont(ctx, ggml_transpose(ctx, ggml_reshape_2d(ctx, x, tokens, width)));
  x = ggml_add(ctx, ggml_add(ctx, x, f32(ctx, patch_b_)),
               f32(ctx, ggml_reshape_2d(ctx, position_, width, tokens)));

  const float scale = 1.0f / std::sqrt(static_cast<float>(head_dim));
  features_layer_ = features_layer;
  for (size_t layer = 0; layer <= layers_.size(); ++layer) {
    if (layer == features_layer) {
      tower_features_ = x;  // [width, patches]; an output, so the allocator keeps it
      ggml_set_name(tower_features_, "tower_features");
      ggml_set_output(tower_features_);
    }
    if (layer == layers_.size()) break;
    const Layer& l = layers_[layer];
    ggml_tensor* h = layer_norm(ctx, x, l.ln1_w, l.ln1_b);
    ggml_tensor* q = ggml_add(ctx, ggml_mul_mat(ctx, l.q_w, h), f32(ctx, l.q_b));
    ggml_tensor* k = ggml_add(ctx, ggml_mul_mat(ctx, l.k_w, h), f32(ctx, l.k_b));
    ggml_tensor* v = ggml_add(ctx, ggml_mul_mat(ctx, l.v_w, h), f32(ctx, l.v_b));
    q = ggml_permute(ctx, ggml_reshape_3d(ctx, q, head_dim, heads, tokens), 0, 2, 1, 3);
    k = ggml_permute(ctx, ggml_reshape_3d(ctx, k, head_dim, heads, tokens), 0, 2, 1, 3);
    v = ggml_cont(ctx,
                  ggml_permute(ctx, ggml_reshape_3d(ctx, v, head_dim, heads, tokens), 1, 2, 0, 3));
    ggml_tensor* scores = ggml_soft_max_ext(ctx, ggml_mul_mat(ctx, k, q), nullptr, scale, 0.0f);
    ggml_tensor* attended = ggml_mul_mat(ctx, v, scores);  // [head_dim, tokens, heads]
    attended = ggml_cont(ctx, ggml_permute(ctx, attended, 0, 2, 1, 3));
    attended = ggml_reshape_2d(ctx, attended, width, tokens);
    x = ggml_add(ctx, x, ggml_add(ctx, ggml_mul_mat(ctx, l.o_w, attended), f32(ctx, l.o_b)));

    h = layer_norm(ctx, x, l.ln2_w, l.ln2_b);
    h = gelu(ctx, ggml_add(ctx, ggml_mul_mat(ctx, l.up_w, h), f32(ctx, l.up_b)),
             config_.tower_gelu);
    x = ggml_add(ctx, x, ggml_add(ctx, ggml_mul_mat(ctx, l.down_w, h), f32(ctx, l.down_b)));
  }
  // What a stop head reads of the frame: the tower's output averaged over patches.
  tower_mean_ = ggml_mean(ctx, ggml_cont(ctx, ggml_transpose(ctx, x)));  // [1, width]
  ggml_set_name(tower_mean_, "tower_mean");
  ggml_set_output(tower_mean_);
  // Projection happens before pooling, as in StreamVLN: the GELU does not commute with it.
  ggml_tensor* y = gelu(ctx, ggml_add(ctx, ggml_mul_mat(ctx, mm0_w_, x), f32(ctx, mm0_b_)),
                        config_.projector_gelu);
  y = ggml_add(ctx, ggml_mul_mat(ctx, mm2_w_, y), f32(ctx, mm2_b_));              // [dim, tokens]
  output_ = ggml_mul_mat(ctx, ggml_cont(ctx, ggml_transpose(ctx, y)), pooling_);  // [dim, out^2]
  ggml_set_name(output_, "pooled");
  ggml_set_output(output_);

  graph_ = ggml_new_graph_custom(ctx, nodes, false);
  ggml_build_forward_expand(graph_, output_);
  ggml_build_forward_expand(graph_, tower_mean_);
  allocator_ = ggml_gallocr_new(ggml_backend_get_default_buffer_type(backend_));
  if (!ggml_gallocr_alloc_graph(allocator_, graph_)) {
    release_graph();  // no half-built graph is ever run: the next call builds again
    throw Error("vision: cannot allocate the compute graph");
  }
}

std::vector<float> GgmlVisionEncoder::encode(const Image& image, VisionTiming* timing,
                                             std::vector<float>* tower_mean,
                                             std::vector<float>* tower_features,
                                             int features_layer) {
  if (features_layer < -1 || features_layer > static_cast<int>(config_.feature_layer))
    throw Error("vision: features_layer " + std::to_string(features_layer) +
                " is outside the tower (0.." + std::to_string(config_.feature_layer) +
                ", or -1 for its output)");
  uint32_t layer = features_layer_;  // any graph serves a call that asks for no hidden state
  if (tower_features)
    layer = features_layer < 0 ? config_.feature_layer : static_cast<uint32_t>(features_layer);
  if (!graph_ || layer != features_layer_) {
    release_graph();
    build_graph(layer);
  }
  auto start = Clock::now();
  const auto planes = preprocess_image(image, image_size(), config_.image_mean, config_.image_std);
  ggml_backend_tensor_set(input_, planes.data(), 0, planes.size() * sizeof(float));
  const double preprocess_ms = ms_since(start);
  start = Clock::now();
  if (ggml_backend_graph_compute(backend_, graph_) != GGML_STATUS_SUCCESS)
    throw Error("vision: graph computation failed");
  std::vector<float> tokens(static_cast<size_t>(tokens_per_frame()) * embedding_dim());
  ggml_backend_tensor_get(output_, tokens.data(), 0, tokens.size() * sizeof(float));
  if (tower_mean) {
    tower_mean->resize(config_.width);
    ggml_backend_tensor_get(tower_mean_, tower_mean->data(), 0, config_.width * sizeof(float));
  }
  if (tower_features) {
    tower_features->resize(static_cast<size_t>(ggml_nelements(tower_features_)));
    ggml_backend_tensor_get(tower_features_, tower_features->data(), 0,
                            ggml_nbytes(tower_features_));
  }
  if (timing) {
    timing->preprocess_ms = preprocess_ms;
    timing->compute_ms = ms_since(start);
  }
  return tokens;
}

}  // namespace

}  // namespace edgevln::vision

namespace edgevln {

std::unique_ptr<VisionEncoder> VisionEncoder::load(const std::string& path,
                                                   const RuntimeOptions& options) {
  return std::make_unique<vision::GgmlVisionEncoder>(path, options);
}

}  // namespace edgevln
