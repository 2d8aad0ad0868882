// Read-only view of a Hugging Face safetensors checkpoint: one file (8-byte header length,
// JSON table, raw bytes) or a sharded set with model.safetensors.index.json. Tensor data stays
// on disk and is read in row ranges, so a converter needs about one chunk of memory.
#pragma once

#include <cstdint>
#include <cstdio>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace edgevln::convert {

enum class StDtype { F32, F16, BF16, Other };

struct StTensor {
  std::string name;
  std::string dtype_name;  // as written in the header: "BF16", "F32", ...
  StDtype dtype = StDtype::Other;
  std::vector<int64_t> shape;  // PyTorch order (last dimension contiguous)
  uint64_t offset = 0;         // absolute file offset of the data
  uint64_t bytes = 0;
  std::string file;            // the shard holding it

  int64_t elements() const;
  int64_t row_length() const { return shape.empty() ? 1 : shape.back(); }
  int64_t rows() const;
};

size_t dtype_size(StDtype dtype);

// One .safetensors file; validates the header and that every tensor's bytes are inside it.
class SafetensorsFile {
 public:
  explicit SafetensorsFile(const std::string& path);
  ~SafetensorsFile();
  SafetensorsFile(const SafetensorsFile&) = delete;
  SafetensorsFile& operator=(const SafetensorsFile&) = delete;

  const std::string& path() const { return path_; }
  const std::vector<StTensor>& tensors() const { return tensors_; }
  const std::map<std::string, std::string>& metadata() const { return metadata_; }
  // Rows [row0, row0 + nrows) of the tensor, converted exactly to F32.
  void read_rows_f32(const StTensor& tensor, int64_t row0, int64_t nrows, float* out) const;

 private:
  std::string path_;
  std::FILE* file_ = nullptr;
  std::vector<StTensor> tensors_;
  std::map<std::string, std::string> metadata_;
};

// A checkpoint folder: model.safetensors.index.json and its shards, or model.safetensors,
// or every *.safetensors file in it.
class SafetensorsCheckpoint {
 public:
  explicit SafetensorsCheckpoint(const std::string& dir);

  const std::string& dir() const { return dir_; }
  const StTensor* find(const std::string& name) const;
  std::vector<const StTensor*> tensors() const;  // sorted by name
  void read_rows_f32(const StTensor& tensor, int64_t row0, int64_t nrows, float* out) const;
  std::string describe_source() const;  // "index + 4 shards" or the single file

 private:
  std::string dir_;
  bool indexed_ = false;
  std::vector<std::unique_ptr<SafetensorsFile>> shards_;
  std::map<std::string, std::pair<size_t, size_t>> by_name_;  // shard index, tensor index
};

// Exact conversions: bf16 is the upper half of an IEEE float.
float bf16_bits_to_f32(uint16_t bits);
void convert_to_f32(StDtype dtype, const uint8_t* data, size_t count, float* out);

}  // namespace edgevln::convert
