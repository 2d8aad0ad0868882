#include "train/f32-tensors.h"

#include <edgevln/edgevln.h>

#include <cstring>

#include "ggml-cpu.h"
#include "model/tensor-encode.h"

namespace edgevln::train {

F32Tensors::F32Tensors(const model::GgufFile& file,
                       const std::function<bool(const std::string&)>& wanted,
                       const std::string& what) {
  std::vector<const model::TensorInfo*> stored;
  for (const auto& info : file.tensors())
    if (wanted(info.name)) stored.push_back(&info);
  ggml_init_params params = {ggml_tensor_overhead() * (stored.size() + 1), nullptr, true};
  ctx_ = ggml_init(params);
  for (const model::TensorInfo* info : stored) {
    ggml_tensor* t = ggml_new_tensor(ctx_, GGML_TYPE_F32, static_cast<int>(info->shape.size()),
                                     info->shape.data());
    ggml_set_name(t, info->name.c_str());
    tensors_.push_back(t);
  }
  buffer_ = ggml_backend_alloc_ctx_tensors_from_buft(ctx_, ggml_backend_cpu_buffer_type());
  if (!buffer_) {
    ggml_free(ctx_);
    throw Error(file.path() + ": cannot allocate the F32 training copy of the " + what);
  }
  std::vector<uint8_t> raw;
  for (size_t i = 0; i < stored.size(); ++i) {
    const model::TensorInfo& info = *stored[i];
    raw.resize(info.bytes);
    file.read_tensor_data(info, raw.data());
    const auto rows =
        model::decode_rows(info.type, raw.data(), ggml_nrows(tensors_[i]), info.shape[0]);
    std::memcpy(tensors_[i]->data, rows.data(), rows.size() * sizeof(float));
  }
}

F32Tensors::~F32Tensors() {
  ggml_backend_buffer_free(buffer_);
  ggml_free(ctx_);
}

ggml_tensor* F32Tensors::find(const std::string& name) const {
  return ggml_get_tensor(ctx_, name.c_str());
}

}  // namespace edgevln::train
