// Chosen tensors of a GGUF as F32 (dequantised from whatever type the file holds) in one ggml
// CPU buffer: the trainable copy a training graph reads in place and the optimizer updates in
// place.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "ggml-backend.h"
#include "ggml.h"
#include "model/gguf-file.h"

namespace edgevln::train {

class F32Tensors {
 public:
  // The tensors whose names `wanted` accepts, in the file's order; `what` names them in errors.
  F32Tensors(const model::GgufFile& file, const std::function<bool(const std::string&)>& wanted,
             const std::string& what);
  ~F32Tensors();
  F32Tensors(const F32Tensors&) = delete;
  F32Tensors& operator=(const F32Tensors&) = delete;

  const std::vector<ggml_tensor*>& all() const { return tensors_; }
  ggml_tensor* find(const std::string& name) const;  // null when absent

 private:
  ggml_context* ctx_ = nullptr;
  ggml_backend_buffer_t buffer_ = nullptr;
  std::vector<ggml_tensor*> tensors_;
};

inline float* f32_data(ggml_tensor* t) {
  return static_cast<float*>(t->data);
}

}  // namespace edgevln::train
