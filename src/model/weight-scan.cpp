#include "model/weight-scan.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "edgevln/edgevln.h"

namespace edgevln::model {

namespace {

constexpr uint64_t kChunkBytes = uint64_t(4) << 20;

int64_t element_count(const TensorInfo& tensor) {
  int64_t n = 1;
  for (int64_t d : tensor.shape) n *= d;
  return n;
}

// Rows are dequantized whole: a quantized row is a whole number of blocks.
void require_finite_tensor(const GgufFile& file, const TensorInfo& tensor) {
  const auto* traits = ggml_get_type_traits(tensor.type);
  if (tensor.type != GGML_TYPE_F32 && !traits->to_float) return;  // not a float type
  const int64_t row_elements = tensor.shape.empty() ? 1 : tensor.shape[0];
  const uint64_t row_bytes = ggml_row_size(tensor.type, row_elements);
  const int64_t rows = row_bytes ? static_cast<int64_t>(tensor.bytes / row_bytes) : 0;
  const int64_t rows_per_chunk = std::max<int64_t>(1, static_cast<int64_t>(kChunkBytes / row_bytes));
  std::vector<uint8_t> raw;
  std::vector<float> values;
  for (int64_t first = 0; first < rows; first += rows_per_chunk) {
    const int64_t count = std::min(rows_per_chunk, rows - first);
    raw.resize(static_cast<size_t>(count) * row_bytes);
    values.resize(static_cast<size_t>(count * row_elements));
    file.read_tensor_bytes(tensor, static_cast<uint64_t>(first) * row_bytes, raw.size(),
                           raw.data());
    if (tensor.type == GGML_TYPE_F32) {
      std::memcpy(values.data(), raw.data(), raw.size());
    } else {
      for (int64_t r = 0; r < count; ++r)
        traits->to_float(raw.data() + r * row_bytes, values.data() + r * row_elements,
                         row_elements);
    }
    for (size_t i = 0; i < values.size(); ++i) {
      if (std::isfinite(values[i])) continue;
      const int64_t element = first * row_elements + static_cast<int64_t>(i);
      throw Error(file.path() + ": tensor '" + tensor.name + "': element " +
                  std::to_string(element) + " (row " + std::to_string(element / row_elements) +
                  ") is " + (std::isnan(values[i]) ? "NaN" : "infinite") +
                  ", expected a finite number");
    }
  }
}

}  // namespace

int require_finite_weights(const GgufFile& file, int64_t max_elements) {
  int scanned = 0;
  for (const TensorInfo& tensor : file.tensors()) {
    if (element_count(tensor) > max_elements) continue;
    require_finite_tensor(file, tensor);
    ++scanned;
  }
  return scanned;
}

}  // namespace edgevln::model
