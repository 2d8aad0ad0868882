// Streaming GGUF writer: declare every tensor, write the header, then hand over each tensor's
// bytes in declaration order. Peak memory is one tensor; the file appears only when finished.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "common/atomic-file.h"
#include "ggml.h"

struct gguf_context;
struct ggml_context;

namespace edgevln::model {

class GgufWriter {
 public:
  explicit GgufWriter(const std::string& path);
  ~GgufWriter();
  GgufWriter(const GgufWriter&) = delete;
  GgufWriter& operator=(const GgufWriter&) = delete;

  gguf_context* meta() { return gguf_; }  // for gguf_set_* calls before write_header()
  void set_string(const std::string& key, const std::string& value);
  void set_u32(const std::string& key, uint32_t value);
  void set_f32(const std::string& key, float value);
  void set_bool(const std::string& key, bool value);
  void set_f32_array(const std::string& key, const std::vector<float>& values);

  // shape in ggml order (shape[0] contiguous).
  void declare_tensor(const std::string& name, ggml_type type, const std::vector<int64_t>& shape);
  void write_header();
  // Bytes of the next declared tensor, exactly ggml_nbytes of it, whole or in parts.
  void write_tensor(const std::string& name, const void* data, size_t bytes);
  void begin_tensor(const std::string& name);
  void write_tensor_part(const void* data, size_t bytes);
  void end_tensor();
  void finish();  // checks every tensor was written, then commits the file

  size_t tensor_bytes(const std::string& name) const;

 private:
  std::string path_;
  AtomicFile file_;
  gguf_context* gguf_ = nullptr;
  ggml_context* tensors_ = nullptr;
  std::vector<std::string> order_;
  size_t next_ = 0;
  size_t open_written_ = 0;
  bool tensor_open_ = false;
  bool header_written_ = false;
};

}  // namespace edgevln::model
