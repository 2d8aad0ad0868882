// The stop-head GGUF (docs/file-formats.md, "Stop head"): edgevln.stop_head.* keys for the
// configuration, trigger and provenance, and one F32 tensor per head_parameters() entry.
#pragma once

#include <string>
#include <vector>

#include "stop/head-config.h"

namespace edgevln::stop {

struct HeadWeights {
  // One per head_parameters(config), same order, each elements() floats.
  std::vector<std::vector<float>> tensors;
  const std::vector<float>& at(size_t index) const { return tensors.at(index); }
};

struct HeadFile {
  HeadConfig config;
  HeadWeights weights;
};

// Validates every key, shape and type, and that every weight is finite; throws naming the
// file and the key or tensor.
HeadFile read_head_file(const std::string& path);
// Atomic: the file appears whole or not at all.
void write_head_file(const std::string& path, const HeadFile& head);

// Seeded initialisation: matrices uniform with PyTorch nn.Linear's bound 1/sqrt(fan_in), the
// positional table uniform with a standard deviation of 0.02, norms at 1, biases and input
// statistics at 0 / 1.
HeadWeights initial_weights(const HeadConfig& config, uint64_t seed);

// For `inspect`: kind, inputs, sizes, trigger, provenance, one field a line.
std::string describe_head_file(const std::string& path);

}  // namespace edgevln::stop
