#include "model/gguf-file.h"

#include <edgevln/edgevln.h>

#include <cstdio>
#include <cstring>
#include <fstream>

#include "common/atomic-file.h"
#include "common/file-kind.h"
#include "gguf.h"

namespace edgevln::model {

std::string shape_string(const std::vector<int64_t>& shape) {
  std::string text = "[";
  for (size_t i = 0; i < shape.size(); ++i) text += (i ? ", " : "") + std::to_string(shape[i]);
  return text + "]";
}

GgufFile::GgufFile(const std::string& path) : path_(path) {
  require_regular_input(path);
  std::ifstream probe(path, std::ios::binary);
  if (!probe) throw Error(path + ": cannot open (missing or unreadable)");
  char magic[4] = {};
  probe.read(magic, 4);
  if (probe.gcount() != 4 || std::memcmp(magic, "GGUF", 4) != 0)
    throw Error(path + ": not a GGUF file (expected the magic 'GGUF' in the first 4 bytes)");
  probe.close();

  gguf_init_params params = {/*no_alloc=*/true, /*ctx=*/nullptr};
  ctx_ = gguf_init_from_file(path.c_str(), params);
  if (!ctx_) throw Error(path + ": corrupt or truncated GGUF header (metadata or tensor table)");

  const uint64_t size = file_size(path);
  const uint64_t data_offset = gguf_get_data_offset(ctx_);
  const int64_t n = gguf_get_n_tensors(ctx_);
  tensors_.reserve(static_cast<size_t>(n));
  for (int64_t i = 0; i < n; ++i) {
    TensorInfo info;
    info.name = gguf_get_tensor_name(ctx_, i);
    info.type = gguf_get_tensor_type(ctx_, i);
    const int64_t* ne = gguf_get_tensor_ne(ctx_, i);
    int dims = GGML_MAX_DIMS;
    while (dims > 1 && ne[dims - 1] == 1) --dims;
    info.shape.assign(ne, ne + dims);
    info.offset = data_offset + gguf_get_tensor_offset(ctx_, i);
    info.bytes = gguf_get_tensor_size(ctx_, i);
    if (info.offset + info.bytes > size) {
      gguf_free(ctx_);
      throw Error(path + ": truncated: tensor '" + info.name + "' ends at byte " +
                  std::to_string(info.offset + info.bytes) + " but the file has " +
                  std::to_string(size) + " bytes");
    }
    tensors_.push_back(std::move(info));
  }
}

GgufFile::~GgufFile() {
  if (ctx_) gguf_free(ctx_);
}

bool GgufFile::has_key(const std::string& key) const {
  return gguf_find_key(ctx_, key.c_str()) >= 0;
}

int64_t GgufFile::require_key(const std::string& key, int expected_type,
                              const char* type_name) const {
  const int64_t id = gguf_find_key(ctx_, key.c_str());
  if (id < 0) throw Error(path_ + ": missing key '" + key + "' (expected " + type_name + ")");
  const auto type = gguf_get_kv_type(ctx_, id);
  if (static_cast<int>(type) != expected_type)
    throw Error(path_ + ": key '" + key + "' has type " + gguf_type_name(type) + ", expected " +
                type_name);
  return id;
}

std::string GgufFile::get_string(const std::string& key) const {
  return gguf_get_val_str(ctx_, require_key(key, GGUF_TYPE_STRING, "a string"));
}

uint32_t GgufFile::get_u32(const std::string& key) const {
  const int64_t id = gguf_find_key(ctx_, key.c_str());
  if (id >= 0 && gguf_get_kv_type(ctx_, id) == GGUF_TYPE_INT32) {
    const int32_t value = gguf_get_val_i32(ctx_, id);
    if (value < 0) throw Error(path_ + ": key '" + key + "' is negative, expected >= 0");
    return static_cast<uint32_t>(value);
  }
  return gguf_get_val_u32(ctx_, require_key(key, GGUF_TYPE_UINT32, "a uint32"));
}

float GgufFile::get_f32(const std::string& key) const {
  return gguf_get_val_f32(ctx_, require_key(key, GGUF_TYPE_FLOAT32, "a float32"));
}

bool GgufFile::get_bool(const std::string& key) const {
  return gguf_get_val_bool(ctx_, require_key(key, GGUF_TYPE_BOOL, "a bool"));
}

int64_t GgufFile::get_integer(const std::string& key) const {
  const int64_t id = gguf_find_key(ctx_, key.c_str());
  if (id < 0) throw Error(path_ + ": missing key '" + key + "' (expected an integer)");
  switch (gguf_get_kv_type(ctx_, id)) {
    case GGUF_TYPE_UINT8:
      return gguf_get_val_u8(ctx_, id);
    case GGUF_TYPE_INT8:
      return gguf_get_val_i8(ctx_, id);
    case GGUF_TYPE_UINT16:
      return gguf_get_val_u16(ctx_, id);
    case GGUF_TYPE_INT16:
      return gguf_get_val_i16(ctx_, id);
    case GGUF_TYPE_UINT32:
      return gguf_get_val_u32(ctx_, id);
    case GGUF_TYPE_INT32:
      return gguf_get_val_i32(ctx_, id);
    case GGUF_TYPE_INT64:
      return gguf_get_val_i64(ctx_, id);
    case GGUF_TYPE_UINT64: {
      const uint64_t value = gguf_get_val_u64(ctx_, id);
      if (value > static_cast<uint64_t>(INT64_MAX))
        throw Error(path_ + ": key '" + key + "' is too large");
      return static_cast<int64_t>(value);
    }
    default:
      throw Error(path_ + ": key '" + key + "' has type " +
                  gguf_type_name(gguf_get_kv_type(ctx_, id)) + ", expected an integer");
  }
}

std::vector<float> GgufFile::get_f32_array(const std::string& key) const {
  const int64_t id = require_key(key, GGUF_TYPE_ARRAY, "an array of float32");
  if (gguf_get_arr_type(ctx_, id) != GGUF_TYPE_FLOAT32)
    throw Error(path_ + ": key '" + key + "' is not an array of float32");
  const auto* data = static_cast<const float*>(gguf_get_arr_data(ctx_, id));
  return std::vector<float>(data, data + gguf_get_arr_n(ctx_, id));
}

size_t GgufFile::get_array_size(const std::string& key) const {
  return gguf_get_arr_n(ctx_, require_key(key, GGUF_TYPE_ARRAY, "an array"));
}

std::string GgufFile::get_string_or(const std::string& key, const std::string& fallback) const {
  return has_key(key) ? get_string(key) : fallback;
}

uint32_t GgufFile::get_u32_or(const std::string& key, uint32_t fallback) const {
  return has_key(key) ? get_u32(key) : fallback;
}

const TensorInfo* GgufFile::find_tensor(const std::string& name) const {
  for (const auto& tensor : tensors_)
    if (tensor.name == name) return &tensor;
  return nullptr;
}

const TensorInfo& GgufFile::require_tensor(const std::string& name,
                                           const std::vector<int64_t>& shape,
                                           const std::vector<ggml_type>& types) const {
  const TensorInfo* tensor = find_tensor(name);
  if (!tensor) throw Error(path_ + ": missing tensor '" + name + "'");
  std::vector<int64_t> expected = shape;
  while (expected.size() > 1 && expected.back() == 1) expected.pop_back();
  if (tensor->shape != expected)
    throw Error(path_ + ": tensor '" + name + "' has shape " + shape_string(tensor->shape) +
                ", expected " + shape_string(expected));
  if (types.empty()) {
    const ggml_type t = tensor->type;
    if (!(ggml_is_quantized(t) || t == GGML_TYPE_F32 || t == GGML_TYPE_F16 || t == GGML_TYPE_BF16))
      throw Error(path_ + ": tensor '" + name + "' has type " + ggml_type_name(t) +
                  ", expected a float or quantized type (a weight)");
  } else {
    bool ok = false;
    std::string allowed;
    for (auto type : types) {
      ok = ok || tensor->type == type;
      allowed += std::string(allowed.empty() ? "" : "|") + ggml_type_name(type);
    }
    if (!ok)
      throw Error(path_ + ": tensor '" + name + "' has type " + ggml_type_name(tensor->type) +
                  ", expected " + allowed);
  }
  return *tensor;
}

void GgufFile::read_tensor_data(const TensorInfo& tensor, void* destination) const {
  read_tensor_bytes(tensor, 0, tensor.bytes, destination);
}

void GgufFile::read_tensor_bytes(const TensorInfo& tensor, uint64_t start, uint64_t bytes,
                                 void* destination) const {
  if (start > tensor.bytes || bytes > tensor.bytes - start)
    throw Error(path_ + ": bytes " + std::to_string(start) + ".." + std::to_string(start + bytes) +
                " are outside tensor '" + tensor.name + "' (" + std::to_string(tensor.bytes) +
                " bytes)");
  FILE* file = std::fopen(path_.c_str(), "rb");
  if (!file) throw Error(path_ + ": cannot open for reading tensor '" + tensor.name + "'");
  const bool ok = fseeko(file, static_cast<off_t>(tensor.offset + start), SEEK_SET) == 0 &&
                  std::fread(destination, 1, bytes, file) == bytes;
  std::fclose(file);
  if (!ok) throw Error(path_ + ": short read of tensor '" + tensor.name + "'");
}

}  // namespace edgevln::model
