#include "quant/imatrix.h"

#include <edgevln/edgevln.h>

#include <cstdint>
#include <cstdio>
#include <memory>

#include "common/file-kind.h"
#include "common/strings.h"
#include "model/gguf-file.h"

namespace edgevln::quant {

namespace {

ImportanceMatrix load_gguf(const std::string& path) {
  model::GgufFile file(path);
  ImportanceMatrix out;
  for (const auto& t : file.tensors()) {
    if (!ends_with(t.name, ".in_sum2")) continue;
    const std::string name = t.name.substr(0, t.name.size() - 8);
    const model::TensorInfo* counts = file.find_tensor(name + ".counts");
    if (!counts) throw Error(path + ": tensor '" + name + ".counts' missing for '" + t.name + "'");
    if (t.type != GGML_TYPE_F32 || counts->type != GGML_TYPE_F32)
      throw Error(path + ": tensor '" + t.name + "' or its counts is not F32");
    std::vector<float> sums(t.bytes / 4), n(counts->bytes / 4);
    file.read_tensor_data(t, sums.data());
    file.read_tensor_data(*counts, n.data());
    if (n.empty() || sums.size() % n.size() != 0)
      throw Error(path + ": tensor '" + t.name + "' does not match its counts");
    const size_t per = sums.size() / n.size();
    auto& e = out[name];
    e.assign(sums.size(), 0.0f);
    for (size_t j = 0; j < n.size(); ++j)
      for (size_t i = 0; i < per; ++i)
        e[j * per + i] = n[j] > 0 ? sums[j * per + i] / n[j] : 1.0f;
  }
  if (out.empty()) throw Error(path + ": no '<tensor>.in_sum2' entries (not an imatrix GGUF)");
  return out;
}

ImportanceMatrix load_legacy(const std::string& path) {
  require_regular_input(path);
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> f(std::fopen(path.c_str(), "rb"), std::fclose);
  if (!f) throw Error(path + ": cannot open");
  auto read_i32 = [&](const char* what) {
    int32_t v;
    if (std::fread(&v, 4, 1, f.get()) != 1) throw Error(path + ": truncated file reading " + what);
    return v;
  };
  ImportanceMatrix out;
  const int32_t n_entries = read_i32("the entry count");
  if (n_entries <= 0 || n_entries > 1000000) throw Error(path + ": not an imatrix .dat file");
  for (int32_t k = 0; k < n_entries; ++k) {
    const int32_t len = read_i32("a name length");
    if (len <= 0 || len > 4096) throw Error(path + ": bad name length in entry " + std::to_string(k));
    std::string name(static_cast<size_t>(len), '\0');
    if (std::fread(name.data(), 1, name.size(), f.get()) != name.size())
      throw Error(path + ": truncated file reading entry " + std::to_string(k));
    const int32_t ncall = read_i32("ncall");
    const int32_t nval = read_i32("nval");
    if (nval <= 0) throw Error(path + ": entry '" + name + "' has no values");
    std::vector<float> v(static_cast<size_t>(nval));
    if (std::fread(v.data(), 4, v.size(), f.get()) != v.size())
      throw Error(path + ": truncated file: entry '" + name + "'");
    if (ncall > 0)
      for (auto& x : v) x /= static_cast<float>(ncall);
    out[name] = std::move(v);
  }
  return out;
}

}  // namespace

ImportanceMatrix load_imatrix(const std::string& path) {
  require_regular_input(path);
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> f(std::fopen(path.c_str(), "rb"), std::fclose);
  if (!f) throw Error(path + ": cannot open the importance matrix");
  char magic[4] = {};
  const bool gguf = std::fread(magic, 1, 4, f.get()) == 4 && std::string(magic, 4) == "GGUF";
  f.reset();
  return gguf ? load_gguf(path) : load_legacy(path);
}

}  // namespace edgevln::quant
