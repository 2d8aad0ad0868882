// A stop head's weights in memory, looked up by tensor name, and the per-episode inference of
// each architecture: the MLP kinds rank each decision alone; LATTE keeps every layer's keys
// and values of its buffer, so a decision costs one new row's work (O(buffer) attention).
#pragma once

#include <edgevln/edgevln.h>

#include <map>
#include <memory>
#include <string>

#include "stop/head-file.h"

namespace edgevln::stop {

class HeadNetwork {
 public:
  HeadNetwork(HeadFile file, std::string where);
  const HeadConfig& config() const { return file_.config; }
  const HeadWeights& weights() const { return file_.weights; }
  const std::string& where() const { return where_; }
  const float* tensor(const std::string& name) const;  // throws naming the tensor
  std::unique_ptr<StopHead::Episode> begin_episode() const;

 private:
  HeadFile file_;
  std::string where_;
  std::map<std::string, size_t> index_;
};

std::unique_ptr<StopHead::Episode> begin_mlp_episode(const HeadNetwork& network);
std::unique_ptr<StopHead::Episode> begin_latte_episode(const HeadNetwork& network);

// Throws naming the head when a decision lacks an input its kind reads.
void require_inputs(const HeadNetwork& network, const StopHeadInputs& inputs);

}  // namespace edgevln::stop
