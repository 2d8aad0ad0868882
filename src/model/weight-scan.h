// Non-finite weights: a NaN or Inf in a tensor passes every shape and type check and then
// turns every answer into NaN without an error, so the readers look for them.
#pragma once

#include <cstdint>

#include "model/gguf-file.h"

namespace edgevln::model {

// Tensors up to this many elements (norms, biases, position embeddings, small heads) are
// scanned whenever a backbone file is read; the large matrices only by inspect --check-weights.
inline constexpr int64_t kScannedAtLoadElements = int64_t(1) << 20;

// Throws edgevln::Error naming the file, the tensor and the first non-finite element of any
// float or quantized tensor of at most `max_elements` elements. Returns the tensors scanned.
int require_finite_weights(const GgufFile& file, int64_t max_elements);

}  // namespace edgevln::model
