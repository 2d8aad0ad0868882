// LATTE, one decision at a time. Decision t enters with the mean of the last `average` hidden
// states (standardised), Linear to the model width plus the learned position min(t, buffer-1),
// then pre-norm encoder layers whose attention reads the last `buffer` decisions (itself
// included: causal, a sliding window once the buffer is full), a final LayerNorm, a Linear to
// one logit and a sigmoid. Each layer's keys and values of earlier decisions are kept, so a
// decision computes one row; the training graph computes whole episodes with the banded
// causal mask that makes the two the same function.
#include <algorithm>
#include <cmath>
#include <vector>

#include "stop/dense.h"
#include "stop/head-inputs.h"
#include "stop/head-network.h"

namespace edgevln::stop {

namespace {

struct LayerTensors {
  const float *ln1_w, *ln1_b, *qkv_w, *qkv_b, *out_w, *out_b, *ln2_w, *ln2_b;
  const float *up_w, *up_b, *down_w, *down_b;
};

class LatteEpisode final : public StopHead::Episode {
 public:
  explicit LatteEpisode(const HeadNetwork& network)
      : net_(network), shape_(network.config().latte) {
    const HeadConfig& c = net_.config();
    for (int b = 0; b < shape_.layers; ++b) {
      const std::string blk = "latte.blk." + std::to_string(b);
      const auto t = [&](const char* name) { return net_.tensor(blk + name); };
      layers_.push_back({t(".ln1.weight"), t(".ln1.bias"), t(".attn_qkv.weight"),
                         t(".attn_qkv.bias"), t(".attn_out.weight"), t(".attn_out.bias"),
                         t(".ln2.weight"), t(".ln2.bias"), t(".ffn_up.weight"), t(".ffn_up.bias"),
                         t(".ffn_down.weight"), t(".ffn_down.bias")});
    }
    const auto w = static_cast<size_t>(shape_.width);
    keys_.assign(static_cast<size_t>(shape_.layers),
                 std::vector<float>(static_cast<size_t>(shape_.buffer) * w));
    values_ = keys_;
    history_.assign(static_cast<size_t>(shape_.average),
                    std::vector<float>(static_cast<size_t>(c.hidden_width)));
  }

  float rank(const StopHeadInputs& inputs) override {
    require_inputs(net_, inputs);
    const HeadConfig& c = net_.config();
    const int width = shape_.width, dim = c.hidden_width;
    const auto W = static_cast<size_t>(width);

    // Causal moving average of the raw hidden states, oldest first.
    std::copy(inputs.hidden, inputs.hidden + dim,
              history_[static_cast<size_t>(t_ % shape_.average)].begin());
    const int averaged = std::min(t_ + 1, shape_.average);
    std::vector<const float*> rows;
    for (int k = t_ - averaged + 1; k <= t_; ++k)
      rows.push_back(history_[static_cast<size_t>(k % shape_.average)].data());
    std::vector<float> x(static_cast<size_t>(dim));
    mean_of_rows(rows.data(), averaged, dim, x.data());
    normalise(x.data(), net_.tensor("norm.hidden.mean"), net_.tensor("norm.hidden.scale"), dim,
              x.data());

    std::vector<float> h(W), a(W), qkv(3 * W), attended(W), delta(W);
    std::vector<float> ffn(static_cast<size_t>(shape_.ffn));
    linear(net_.tensor("latte.in.weight"), net_.tensor("latte.in.bias"), dim, width, x.data(),
           h.data());
    const float* position =
        net_.tensor("latte.pos") + static_cast<size_t>(std::min(t_, shape_.buffer - 1)) * W;
    for (size_t i = 0; i < W; ++i) h[i] += position[i];

    const int slot = t_ % shape_.buffer;
    const int first = std::max(0, t_ - shape_.buffer + 1);
    const int heads = shape_.heads, head_dim = width / heads;
    const float scale = 1.0f / std::sqrt(static_cast<float>(head_dim));
    std::vector<float> scores(static_cast<size_t>(t_ - first + 1));
    for (size_t l = 0; l < layers_.size(); ++l) {
      const LayerTensors& L = layers_[l];
      layer_norm(h.data(), L.ln1_w, L.ln1_b, width, c.layer_norm_eps, a.data());
      linear(L.qkv_w, L.qkv_b, width, 3 * width, a.data(), qkv.data());
      std::copy(qkv.begin() + static_cast<long>(W), qkv.begin() + static_cast<long>(2 * W),
                keys_[l].begin() + static_cast<long>(slot * W));
      std::copy(qkv.begin() + static_cast<long>(2 * W), qkv.end(),
                values_[l].begin() + static_cast<long>(slot * W));
      for (int head = 0; head < heads; ++head) {
        const float* q = qkv.data() + head * head_dim;
        float top = -INFINITY;
        for (int j = first; j <= t_; ++j) {
          const float* k = keys_[l].data() + static_cast<size_t>(j % shape_.buffer) * W +
                           static_cast<size_t>(head * head_dim);
          float& s = scores[static_cast<size_t>(j - first)];
          s = dot(q, k, head_dim) * scale;
          top = std::max(top, s);
        }
        double sum = 0;
        for (float& s : scores) {
          s = std::exp(s - top);
          sum += s;
        }
        float* out = attended.data() + head * head_dim;
        std::fill(out, out + head_dim, 0.0f);
        for (int j = first; j <= t_; ++j) {
          const float p = static_cast<float>(scores[static_cast<size_t>(j - first)] / sum);
          const float* v = values_[l].data() + static_cast<size_t>(j % shape_.buffer) * W +
                           static_cast<size_t>(head * head_dim);
          for (int d = 0; d < head_dim; ++d) out[d] += p * v[d];
        }
      }
      linear(L.out_w, L.out_b, width, width, attended.data(), delta.data());
      for (size_t i = 0; i < W; ++i) h[i] += delta[i];
      layer_norm(h.data(), L.ln2_w, L.ln2_b, width, c.layer_norm_eps, a.data());
      linear(L.up_w, L.up_b, width, shape_.ffn, a.data(), ffn.data());
      relu(ffn.data(), shape_.ffn);
      linear(L.down_w, L.down_b, shape_.ffn, width, ffn.data(), delta.data());
      for (size_t i = 0; i < W; ++i) h[i] += delta[i];
    }
    layer_norm(h.data(), net_.tensor("latte.out_norm.weight"), net_.tensor("latte.out_norm.bias"),
               width, c.layer_norm_eps, a.data());
    float logit = 0;
    linear(net_.tensor("latte.out.weight"), net_.tensor("latte.out.bias"), width, 1, a.data(),
           &logit);
    ++t_;
    return sigmoid(logit);
  }

 private:
  const HeadNetwork& net_;
  LatteShape shape_;
  std::vector<LayerTensors> layers_;
  std::vector<std::vector<float>> keys_, values_;  // per layer: buffer x width, ring by t
  std::vector<std::vector<float>> history_;        // the last `average` raw hidden states
  int t_ = 0;                                      // decisions ranked so far
};

}  // namespace

std::unique_ptr<StopHead::Episode> begin_latte_episode(const HeadNetwork& network) {
  return std::make_unique<LatteEpisode>(network);
}

}  // namespace edgevln::stop
