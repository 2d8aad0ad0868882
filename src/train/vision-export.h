// Writes a trained vision side as a vision GGUF that VisionEncoder loads: the init file's
// metadata and tensor types, the trained values.
#pragma once

#include <string>

#include "train/vision-graph.h"

namespace edgevln::train {

// Every tensor of `init_path` from `weights` (in the init file's type and order), the key
// edgevln.train.vision set to `provenance`; written atomically.
void export_vision(const std::string& init_path, const VisionWeights& weights,
                   const std::string& path, const std::string& provenance);

}  // namespace edgevln::train
