// One safetensors file (convert::SafetensorsFile: header length, JSON table, dtypes, shapes and
// data offsets), and its first and last rows converted to F32 as the converter reads them.
#include <cstdint>
#include <vector>

#include "convert/safetensors.h"
#include "fuzz-support.h"

using namespace edgevln;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string& path = fuzz::input_file(data, size);
  fuzz::expect_clean([&] {
    const convert::SafetensorsFile file(path);
    (void)file.metadata();
    std::vector<float> row;
    for (const convert::StTensor& tensor : file.tensors()) {
      const int64_t rows = tensor.rows();
      if (rows <= 0) continue;
      row.resize(static_cast<size_t>(tensor.row_length()));
      fuzz::expect_clean([&] { file.read_rows_f32(tensor, 0, 1, row.data()); });
      fuzz::expect_clean([&] { file.read_rows_f32(tensor, rows - 1, 1, row.data()); });
    }
  });
  return 0;
}
