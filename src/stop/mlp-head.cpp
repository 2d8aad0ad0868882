// The MLP kinds: standardised inputs (the FiLM kind modulates the vision features by the
// instruction), then Linear+ReLU layers and a Linear to one logit, then a sigmoid.
#include <vector>

#include "stop/dense.h"
#include "stop/head-inputs.h"
#include "stop/head-network.h"

namespace edgevln::stop {

namespace {

class MlpEpisode final : public StopHead::Episode {
 public:
  explicit MlpEpisode(const HeadNetwork& network) : net_(network) {}

  float rank(const StopHeadInputs& inputs) override {
    require_inputs(net_, inputs);
    const HeadConfig& c = net_.config();
    std::vector<float> x(static_cast<size_t>(c.input_width()));
    switch (c.kind) {
      case HeadKind::MlpHidden:
        standardise(InputGroup::Hidden, inputs.hidden, x.data());
        break;
      case HeadKind::MlpVision:
        standardise(InputGroup::Vision, inputs.vision, x.data());
        break;
      case HeadKind::MlpConcat:
        standardise(InputGroup::Vision, inputs.vision, x.data());
        standardise(InputGroup::Instruction, inputs.instruction, x.data() + c.vision_width);
        break;
      case HeadKind::MlpFilm: {
        // The instruction is the episode's: its modulation is computed once.
        if (film_.empty()) {
          std::vector<float> text(static_cast<size_t>(c.instruction_width));
          standardise(InputGroup::Instruction, inputs.instruction, text.data());
          film_.resize(2 * static_cast<size_t>(c.vision_width));
          linear(net_.tensor("film.weight"), net_.tensor("film.bias"), c.instruction_width,
                 2 * c.vision_width, text.data(), film_.data());
        }
        standardise(InputGroup::Vision, inputs.vision, x.data());
        for (int i = 0; i < c.vision_width; ++i)
          x[i] = x[i] * (1.0f + film_[i]) + film_[c.vision_width + i];
        break;
      }
      case HeadKind::Latte:
        throw Error(net_.where() + ": not an MLP head");
    }
    std::vector<float> y;
    int in = c.input_width();
    for (size_t layer = 0; layer <= c.mlp_widths.size(); ++layer) {
      const int out = layer < c.mlp_widths.size() ? c.mlp_widths[layer] : 1;
      const std::string name = "mlp." + std::to_string(layer);
      y.assign(static_cast<size_t>(out), 0.0f);
      linear(net_.tensor(name + ".weight"), net_.tensor(name + ".bias"), in, out, x.data(),
             y.data());
      if (layer < c.mlp_widths.size()) relu(y.data(), out);
      x.swap(y);
      in = out;
    }
    return sigmoid(x[0]);
  }

 private:
  void standardise(InputGroup group, const float* input, float* out) const {
    const std::string base = std::string("norm.") + group_name(group);
    normalise(input, net_.tensor(base + ".mean"), net_.tensor(base + ".scale"),
              group_width(net_.config(), group), out);
  }

  const HeadNetwork& net_;
  std::vector<float> film_;
};

}  // namespace

std::unique_ptr<StopHead::Episode> begin_mlp_episode(const HeadNetwork& network) {
  return std::make_unique<MlpEpisode>(network);
}

}  // namespace edgevln::stop
