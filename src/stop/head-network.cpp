#include "stop/head-network.h"

namespace edgevln::stop {

HeadNetwork::HeadNetwork(HeadFile file, std::string where)
    : file_(std::move(file)), where_(std::move(where)) {
  const auto specs = head_parameters(file_.config);
  if (specs.size() != file_.weights.tensors.size())
    throw Error(where_ + ": " + std::to_string(file_.weights.tensors.size()) +
                " weight tensors, expected " + std::to_string(specs.size()));
  for (size_t i = 0; i < specs.size(); ++i) {
    if (file_.weights.tensors[i].size() != static_cast<size_t>(specs[i].elements()))
      throw Error(where_ + ": tensor '" + specs[i].name + "' holds " +
                  std::to_string(file_.weights.tensors[i].size()) + " floats, expected " +
                  std::to_string(specs[i].elements()));
    index_[specs[i].name] = i;
  }
}

const float* HeadNetwork::tensor(const std::string& name) const {
  const auto it = index_.find(name);
  if (it == index_.end()) throw Error(where_ + ": no tensor '" + name + "'");
  return file_.weights.tensors[it->second].data();
}

std::unique_ptr<StopHead::Episode> HeadNetwork::begin_episode() const {
  return config().kind == HeadKind::Latte ? begin_latte_episode(*this) : begin_mlp_episode(*this);
}

void require_inputs(const HeadNetwork& network, const StopHeadInputs& inputs) {
  const HeadConfig& c = network.config();
  const auto missing = [&](const char* what) {
    throw Error(network.where() + ": a " + kind_name(c.kind) + " head reads the " + what +
                ", which this decision did not provide");
  };
  if (c.reads_hidden() && !inputs.hidden) missing("hidden state");
  if (c.reads_vision() && !inputs.vision) missing("vision features");
  if (c.reads_instruction() && !inputs.instruction) missing("instruction embedding");
}

}  // namespace edgevln::stop
