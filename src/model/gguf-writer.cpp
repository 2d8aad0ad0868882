#include "model/gguf-writer.h"

#include <edgevln/edgevln.h>

#include "gguf.h"

namespace edgevln::model {

namespace {
constexpr size_t kMaxTensors = 8192;
}

GgufWriter::GgufWriter(const std::string& path) : path_(path), file_(path) {
  gguf_ = gguf_init_empty();
  ggml_init_params params = {ggml_tensor_overhead() * kMaxTensors, nullptr, /*no_alloc=*/true};
  tensors_ = ggml_init(params);
}

GgufWriter::~GgufWriter() {
  gguf_free(gguf_);
  ggml_free(tensors_);
}

void GgufWriter::set_string(const std::string& key, const std::string& value) {
  gguf_set_val_str(gguf_, key.c_str(), value.c_str());
}
void GgufWriter::set_u32(const std::string& key, uint32_t value) {
  gguf_set_val_u32(gguf_, key.c_str(), value);
}
void GgufWriter::set_f32(const std::string& key, float value) {
  gguf_set_val_f32(gguf_, key.c_str(), value);
}
void GgufWriter::set_bool(const std::string& key, bool value) {
  gguf_set_val_bool(gguf_, key.c_str(), value);
}
void GgufWriter::set_f32_array(const std::string& key, const std::vector<float>& values) {
  gguf_set_arr_data(gguf_, key.c_str(), GGUF_TYPE_FLOAT32, values.data(), values.size());
}

void GgufWriter::declare_tensor(const std::string& name, ggml_type type,
                                const std::vector<int64_t>& shape) {
  if (header_written_) throw Error(path_ + ": tensor '" + name + "' declared after the header");
  if (shape.empty() || shape.size() > GGML_MAX_DIMS)
    throw Error(path_ + ": tensor '" + name + "' needs 1 to 4 dimensions");
  if (shape[0] % ggml_blck_size(type) != 0)
    throw Error(path_ + ": tensor '" + name + "': row length " + std::to_string(shape[0]) +
                " is not a multiple of the " + ggml_type_name(type) + " block size " +
                std::to_string(ggml_blck_size(type)));
  if (order_.size() >= kMaxTensors) throw Error(path_ + ": too many tensors");
  if (gguf_find_tensor(gguf_, name.c_str()) >= 0)
    throw Error(path_ + ": tensor '" + name + "' declared twice");
  ggml_tensor* tensor =
      ggml_new_tensor(tensors_, type, static_cast<int>(shape.size()), shape.data());
  ggml_set_name(tensor, name.c_str());
  gguf_add_tensor(gguf_, tensor);
  order_.push_back(name);
}

size_t GgufWriter::tensor_bytes(const std::string& name) const {
  const int64_t id = gguf_find_tensor(gguf_, name.c_str());
  if (id < 0) throw Error(path_ + ": tensor '" + name + "' was not declared");
  return gguf_get_tensor_size(gguf_, id);
}

void GgufWriter::write_header() {
  std::vector<uint8_t> meta(gguf_get_meta_size(gguf_));
  gguf_get_meta_data(gguf_, meta.data());
  file_.write(meta.data(), meta.size());
  header_written_ = true;
}

void GgufWriter::write_tensor(const std::string& name, const void* data, size_t bytes) {
  begin_tensor(name);
  write_tensor_part(data, bytes);
  end_tensor();
}

void GgufWriter::begin_tensor(const std::string& name) {
  if (!header_written_) write_header();
  if (tensor_open_) throw Error(path_ + ": tensor '" + name + "' begun inside another tensor");
  if (next_ >= order_.size() || order_[next_] != name)
    throw Error(path_ + ": tensor '" + name + "' written out of declaration order (expected '" +
                (next_ < order_.size() ? order_[next_] : std::string("<none>")) + "')");
  tensor_open_ = true;
  open_written_ = 0;
}

void GgufWriter::write_tensor_part(const void* data, size_t bytes) {
  if (!tensor_open_) throw Error(path_ + ": tensor data written outside begin_tensor/end_tensor");
  const size_t expected = tensor_bytes(order_[next_]);
  if (open_written_ + bytes > expected)
    throw Error(path_ + ": tensor '" + order_[next_] + "' given more than its " +
                std::to_string(expected) + " bytes");
  file_.write(data, bytes);
  open_written_ += bytes;
}

void GgufWriter::end_tensor() {
  const std::string& name = order_[next_];
  const size_t expected = tensor_bytes(name);
  if (open_written_ != expected)
    throw Error(path_ + ": tensor '" + name + "' has " + std::to_string(open_written_) +
                " bytes, expected " + std::to_string(expected));
  const size_t alignment = gguf_get_alignment(gguf_);
  file_.write_zeros((alignment - expected % alignment) % alignment);
  tensor_open_ = false;
  ++next_;
}

void GgufWriter::finish() {
  if (!header_written_) write_header();
  if (next_ != order_.size())
    throw Error(path_ + ": only " + std::to_string(next_) + " of " + std::to_string(order_.size()) +
                " tensors were written");
  file_.commit();
}

}  // namespace edgevln::model
