#include "convert/safetensors.h"

#include <edgevln/edgevln.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "common/file-kind.h"
#include "ggml.h"

namespace fs = std::filesystem;

namespace edgevln::convert {

namespace {

StDtype parse_dtype(const std::string& name) {
  if (name == "F32") return StDtype::F32;
  if (name == "F16") return StDtype::F16;
  if (name == "BF16") return StDtype::BF16;
  return StDtype::Other;
}

size_t other_dtype_size(const std::string& name) {
  if (name == "F64" || name == "I64" || name == "U64") return 8;
  if (name == "I32" || name == "U32") return 4;
  if (name == "I16" || name == "U16") return 2;
  if (name == "I8" || name == "U8" || name == "BOOL" || name == "F8_E4M3" || name == "F8_E5M2")
    return 1;
  return 0;
}

std::string shape_text(const std::vector<int64_t>& shape) {
  std::string s = "[";
  for (size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + std::to_string(shape[i]);
  return s + "]";
}

}  // namespace

int64_t StTensor::elements() const {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  return n;
}

int64_t StTensor::rows() const {
  const int64_t r = row_length();
  return r == 0 ? 0 : elements() / r;
}

size_t dtype_size(StDtype dtype) {
  switch (dtype) {
    case StDtype::F32: return 4;
    case StDtype::F16:
    case StDtype::BF16: return 2;
    default: return 0;
  }
}

float bf16_bits_to_f32(uint16_t bits) {
  const uint32_t word = static_cast<uint32_t>(bits) << 16;
  float value;
  std::memcpy(&value, &word, sizeof value);
  return value;
}

void convert_to_f32(StDtype dtype, const uint8_t* data, size_t count, float* out) {
  switch (dtype) {
    case StDtype::F32:
      std::memcpy(out, data, count * 4);
      return;
    case StDtype::F16:
      for (size_t i = 0; i < count; ++i) {
        uint16_t h;
        std::memcpy(&h, data + 2 * i, 2);
        out[i] = ggml_fp16_to_fp32(h);
      }
      return;
    case StDtype::BF16:
      for (size_t i = 0; i < count; ++i) {
        uint16_t b;
        std::memcpy(&b, data + 2 * i, 2);
        out[i] = bf16_bits_to_f32(b);
      }
      return;
    default:
      throw Error("convert_to_f32: unsupported dtype");
  }
}

SafetensorsFile::SafetensorsFile(const std::string& path) : path_(path) {
  require_regular_input(path);
  // Owned here until the header is accepted: a throwing constructor runs no destructor, and a
  // refused file must not stay open.
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> owned(std::fopen(path.c_str(), "rb"),
                                                        &std::fclose);
  file_ = owned.get();
  if (!file_) throw Error(path + ": cannot open (" + std::strerror(errno) + ")");
  std::error_code ec;
  const uint64_t file_size = fs::file_size(path, ec);
  if (ec) throw Error(path + ": cannot stat: " + ec.message());
  uint8_t len_bytes[8];
  if (file_size < 8 || std::fread(len_bytes, 1, 8, file_) != 8)
    throw Error(path + ": truncated file: " + std::to_string(file_size) +
                " bytes, shorter than the 8-byte safetensors header length");
  uint64_t header_len = 0;
  for (int i = 7; i >= 0; --i) header_len = (header_len << 8) | len_bytes[i];
  if (header_len > file_size - 8 || header_len > (uint64_t(1) << 31))
    throw Error(path + ": truncated file or not safetensors: header length " +
                std::to_string(header_len) + " bytes, file holds " + std::to_string(file_size));
  std::string header(header_len, '\0');
  if (std::fread(header.data(), 1, header_len, file_) != header_len)
    throw Error(path + ": truncated file while reading the JSON header");
  nlohmann::json table;
  try {
    table = nlohmann::json::parse(header);
  } catch (const std::exception& e) {
    throw Error(path + ": the safetensors header is not valid JSON: " + e.what());
  }
  if (!table.is_object()) throw Error(path + ": the safetensors header is not a JSON object");
  const uint64_t data_start = 8 + header_len;
  for (auto it = table.begin(); it != table.end(); ++it) {
    if (it.key() == "__metadata__") {
      if (it->is_object())
        for (auto m = it->begin(); m != it->end(); ++m)
          if (m->is_string()) metadata_[m.key()] = m->get<std::string>();
      continue;
    }
    const auto& entry = it.value();
    StTensor t;
    t.name = it.key();
    t.file = path;
    try {
      t.dtype_name = entry.at("dtype").get<std::string>();
      t.shape = entry.at("shape").get<std::vector<int64_t>>();
      const auto offsets = entry.at("data_offsets").get<std::vector<uint64_t>>();
      if (offsets.size() != 2 || offsets[1] < offsets[0]) throw Error("bad data_offsets");
      t.offset = data_start + offsets[0];
      t.bytes = offsets[1] - offsets[0];
    } catch (const std::exception& e) {
      throw Error(path + ": tensor '" + t.name + "': malformed header entry (" + e.what() + ")");
    }
    t.dtype = parse_dtype(t.dtype_name);
    const size_t esize = t.dtype == StDtype::Other ? other_dtype_size(t.dtype_name)
                                                   : dtype_size(t.dtype);
    if (esize == 0)
      throw Error(path + ": tensor '" + t.name + "': unknown dtype '" + t.dtype_name + "'");
    for (int64_t d : t.shape)
      if (d < 0) throw Error(path + ": tensor '" + t.name + "': negative dimension");
    if (static_cast<uint64_t>(t.elements()) * esize != t.bytes)
      throw Error(path + ": tensor '" + t.name + "': " + std::to_string(t.bytes) +
                  " data bytes for shape " + shape_text(t.shape) + " of " + t.dtype_name +
                  ", expected " + std::to_string(static_cast<uint64_t>(t.elements()) * esize));
    if (t.offset + t.bytes > file_size)
      throw Error(path + ": truncated file: tensor '" + t.name + "' needs bytes up to " +
                  std::to_string(t.offset + t.bytes) + ", the file holds " +
                  std::to_string(file_size));
    tensors_.push_back(std::move(t));
  }
  std::sort(tensors_.begin(), tensors_.end(),
            [](const StTensor& a, const StTensor& b) { return a.offset < b.offset; });
  owned.release();
}

SafetensorsFile::~SafetensorsFile() {
  if (file_) std::fclose(file_);
}

void SafetensorsFile::read_rows_f32(const StTensor& t, int64_t row0, int64_t nrows,
                                    float* out) const {
  if (t.dtype == StDtype::Other)
    throw Error(path_ + ": tensor '" + t.name + "' has dtype " + t.dtype_name +
                ", expected BF16, F16 or F32");
  const size_t esize = dtype_size(t.dtype);
  const auto count = static_cast<size_t>(nrows * t.row_length());
  const uint64_t start = t.offset + static_cast<uint64_t>(row0 * t.row_length()) * esize;
  std::vector<uint8_t> raw(count * esize);
  if (fseeko(file_, static_cast<off_t>(start), SEEK_SET) != 0 ||
      std::fread(raw.data(), 1, raw.size(), file_) != raw.size())
    throw Error(path_ + ": truncated file: cannot read tensor '" + t.name + "' rows " +
                std::to_string(row0) + ".." + std::to_string(row0 + nrows));
  convert_to_f32(t.dtype, raw.data(), count, out);
}

SafetensorsCheckpoint::SafetensorsCheckpoint(const std::string& dir) : dir_(dir) {
  if (!fs::is_directory(dir)) throw Error(dir + ": not a checkpoint folder");
  const fs::path index_path = fs::path(dir) / "model.safetensors.index.json";
  std::vector<std::string> shard_names;
  std::map<std::string, std::string> weight_map;
  if (fs::exists(index_path)) {
    indexed_ = true;
    nlohmann::json index;
    try {
      require_regular_input(index_path.string());
      std::FILE* f = std::fopen(index_path.c_str(), "rb");
      if (!f) throw Error("cannot open");
      std::string text;
      char buf[65536];
      size_t n;
      while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) text.append(buf, n);
      std::fclose(f);
      index = nlohmann::json::parse(text);
      for (auto it = index.at("weight_map").begin(); it != index.at("weight_map").end(); ++it)
        weight_map[it.key()] = it->get<std::string>();
    } catch (const std::exception& e) {
      throw Error(index_path.string() + ": cannot read the weight_map (" + e.what() + ")");
    }
    for (const auto& [name, shard] : weight_map)
      if (std::find(shard_names.begin(), shard_names.end(), shard) == shard_names.end())
        shard_names.push_back(shard);
    std::sort(shard_names.begin(), shard_names.end());
    for (const auto& shard : shard_names) {
      const fs::path p = fs::path(dir) / shard;
      if (!fs::exists(p)) {
        std::string example;
        size_t count = 0;
        for (const auto& [name, s] : weight_map)
          if (s == shard) {
            if (example.empty()) example = name;
            ++count;
          }
        throw Error(p.string() + ": missing shard, named by model.safetensors.index.json for " +
                    std::to_string(count) + " tensors (e.g. '" + example + "')");
      }
    }
  } else if (fs::exists(fs::path(dir) / "model.safetensors")) {
    shard_names.push_back("model.safetensors");
  } else {
    for (const auto& entry : fs::directory_iterator(dir))
      if (entry.path().extension() == ".safetensors")
        shard_names.push_back(entry.path().filename().string());
    std::sort(shard_names.begin(), shard_names.end());
    if (shard_names.empty())
      throw Error(dir + ": no model.safetensors.index.json, model.safetensors or *.safetensors");
  }
  for (const auto& shard : shard_names) {
    shards_.push_back(std::make_unique<SafetensorsFile>((fs::path(dir) / shard).string()));
    const auto& file = *shards_.back();
    for (size_t i = 0; i < file.tensors().size(); ++i) {
      const auto& name = file.tensors()[i].name;
      auto [it, inserted] = by_name_.emplace(name, std::make_pair(shards_.size() - 1, i));
      if (!inserted)
        throw Error(file.path() + ": tensor '" + name + "' is also in " +
                    shards_[it->second.first]->path());
      if (indexed_) {
        auto w = weight_map.find(name);
        if (w == weight_map.end())
          throw Error(file.path() + ": tensor '" + name +
                      "' is not listed in model.safetensors.index.json");
        if (w->second != shard)
          throw Error(file.path() + ": tensor '" + name +
                      "' is listed in model.safetensors.index.json under " + w->second);
      }
    }
  }
  for (const auto& [name, shard] : weight_map)
    if (!by_name_.count(name))
      throw Error((fs::path(dir) / shard).string() + ": missing tensor '" + name +
                  "' (listed in model.safetensors.index.json)");
}

const StTensor* SafetensorsCheckpoint::find(const std::string& name) const {
  auto it = by_name_.find(name);
  if (it == by_name_.end()) return nullptr;
  return &shards_[it->second.first]->tensors()[it->second.second];
}

std::vector<const StTensor*> SafetensorsCheckpoint::tensors() const {
  std::vector<const StTensor*> out;
  for (const auto& [name, where] : by_name_)
    out.push_back(&shards_[where.first]->tensors()[where.second]);
  return out;
}

void SafetensorsCheckpoint::read_rows_f32(const StTensor& tensor, int64_t row0, int64_t nrows,
                                          float* out) const {
  auto it = by_name_.find(tensor.name);
  if (it == by_name_.end()) throw Error(dir_ + ": unknown tensor '" + tensor.name + "'");
  shards_[it->second.first]->read_rows_f32(tensor, row0, nrows, out);
}

std::string SafetensorsCheckpoint::describe_source() const {
  if (indexed_)
    return "model.safetensors.index.json + " + std::to_string(shards_.size()) + " shard(s)";
  return std::to_string(shards_.size()) + " safetensors file(s)";
}

}  // namespace edgevln::convert
