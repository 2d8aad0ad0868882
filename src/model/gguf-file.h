// Read-only view of a GGUF file's metadata and tensor table, with errors that name the file,
// the key or tensor, and what was expected. Tensor data stays on disk until asked for.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "ggml.h"

struct gguf_context;

namespace edgevln::model {

struct TensorInfo {
  std::string name;
  ggml_type type = GGML_TYPE_F32;
  std::vector<int64_t> shape;  // ggml order: shape[0] is the contiguous dimension
  uint64_t offset = 0;         // absolute file offset of the data
  uint64_t bytes = 0;
};

class GgufFile {
 public:
  explicit GgufFile(const std::string& path);  // validates header and that the data is whole
  ~GgufFile();
  GgufFile(const GgufFile&) = delete;
  GgufFile& operator=(const GgufFile&) = delete;

  const std::string& path() const { return path_; }
  gguf_context* raw() const { return ctx_; }

  bool has_key(const std::string& key) const;
  std::string get_string(const std::string& key) const;
  uint32_t get_u32(const std::string& key) const;
  float get_f32(const std::string& key) const;
  bool get_bool(const std::string& key) const;
  // Any integer type (writers differ: ours write uint32, llama-quantize's overrides int64).
  int64_t get_integer(const std::string& key) const;
  std::vector<float> get_f32_array(const std::string& key) const;
  size_t get_array_size(const std::string& key) const;
  std::string get_string_or(const std::string& key, const std::string& fallback) const;
  uint32_t get_u32_or(const std::string& key, uint32_t fallback) const;

  const std::vector<TensorInfo>& tensors() const { return tensors_; }
  const TensorInfo* find_tensor(const std::string& name) const;
  // The tensor, checked for type (any of `types`; empty = any float or quantized type, what a
  // weight may be: an integer or F64 tensor would abort inside ggml's matmul) and ggml shape.
  const TensorInfo& require_tensor(const std::string& name, const std::vector<int64_t>& shape,
                                   const std::vector<ggml_type>& types = {}) const;
  void read_tensor_data(const TensorInfo& tensor, void* destination) const;
  // `bytes` of the tensor's data from `start` on (row ranges of a large matrix).
  void read_tensor_bytes(const TensorInfo& tensor, uint64_t start, uint64_t bytes,
                         void* destination) const;

 private:
  int64_t require_key(const std::string& key, int expected_type, const char* type_name) const;

  std::string path_;
  gguf_context* ctx_ = nullptr;
  std::vector<TensorInfo> tensors_;
};

std::string shape_string(const std::vector<int64_t>& shape);

}  // namespace edgevln::model
