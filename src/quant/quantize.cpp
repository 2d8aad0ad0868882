#include "quant/quantize.h"

#include <edgevln/edgevln.h>

#include <algorithm>
#include <cctype>
#include <cfloat>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <regex>
#include <thread>

#include "common/thread-count.h"
#include "gguf.h"
#include "model/backbone-format.h"
#include "model/gguf-file.h"
#include "model/gguf-writer.h"
#include "model/tensor-encode.h"
#include "quant/imatrix.h"

namespace edgevln::quant {

namespace {

void set_metadata(model::GgufWriter& writer, const MetadataOverride& m) {
  using Type = MetadataOverride::Type;
  switch (m.type) {
    case Type::Int:  // uint32 where it fits, as our writers and llama.cpp's count keys are
      if (m.int_value >= 0 && m.int_value <= static_cast<int64_t>(UINT32_MAX))
        writer.set_u32(m.key, static_cast<uint32_t>(m.int_value));
      else
        gguf_set_val_i64(writer.meta(), m.key.c_str(), m.int_value);
      return;
    case Type::Float:
      writer.set_f32(m.key, static_cast<float>(m.float_value));
      return;
    case Type::Bool:
      writer.set_bool(m.key, m.bool_value);
      return;
    case Type::Str:
      writer.set_string(m.key, m.str_value);
      return;
  }
}

bool is_ffn(const std::string& n) {
  static const std::regex re(R"(^blk\.\d+\.ffn_(gate|up|down)\.weight$)");
  return std::regex_match(n, re);
}

bool is_linear(const std::string& n) {
  static const std::regex re(
      R"(^(blk\.\d+\.(attn_(q|k|v|output)|ffn_(gate|up|down))\.weight|output\.weight)$)");
  return std::regex_match(n, re);
}

struct Rule {
  std::regex pattern;
  std::string target;
};

// Runs fn(first_row, n_rows) over [0, nrows) on up to `threads` threads.
template <typename Fn>
void parallel_rows(int64_t nrows, int threads, Fn fn) {
  const int64_t n_threads = std::max<int64_t>(1, std::min<int64_t>(threads, nrows));
  if (n_threads == 1) return fn(int64_t(0), nrows);
  std::vector<std::thread> pool;
  std::vector<std::exception_ptr> errors(static_cast<size_t>(n_threads));
  const int64_t per = (nrows + n_threads - 1) / n_threads;
  for (int64_t t = 0; t < n_threads; ++t) {
    const int64_t r0 = t * per, n = std::min(per, nrows - r0);
    if (n <= 0) break;
    pool.emplace_back([&, t, r0, n] {
      try {
        fn(r0, n);
      } catch (...) {
        errors[static_cast<size_t>(t)] = std::current_exception();
      }
    });
  }
  for (auto& th : pool) th.join();
  for (auto& e : errors)
    if (e) std::rethrow_exception(e);
}

class RangeReader {
 public:
  explicit RangeReader(const std::string& path)
      : path_(path), f_(std::fopen(path.c_str(), "rb"), std::fclose) {
    if (!f_) throw Error(path + ": cannot open");
  }
  void read(uint64_t offset, void* out, size_t bytes, const std::string& tensor) {
    if (fseeko(f_.get(), static_cast<off_t>(offset), SEEK_SET) != 0 ||
        std::fread(out, 1, bytes, f_.get()) != bytes)
      throw Error(path_ + ": truncated file reading tensor '" + tensor + "'");
  }

 private:
  std::string path_;
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> f_;
};

}  // namespace

Policy parse_policy(const std::string& name) {
  if (name == "ffn") return Policy::Ffn;
  if (name == "all-linear") return Policy::AllLinear;
  if (name == "custom") return Policy::Custom;
  throw Error("--policy: unknown policy '" + name + "' (expected ffn, all-linear or custom)");
}

const char* policy_name(Policy p) {
  return p == Policy::Ffn ? "ffn" : p == Policy::AllLinear ? "all-linear" : "custom";
}

MetadataOverride parse_metadata_override(const std::string& text) {
  const std::string what = "--override-kv '" + text + "'";
  const auto eq = text.find('=');
  const auto colon = eq == std::string::npos ? eq : text.find(':', eq);
  if (eq == std::string::npos || eq == 0 || colon == std::string::npos)
    throw Error(what + ": expected KEY=TYPE:VALUE with TYPE int, float, bool or str");
  MetadataOverride m;
  m.key = text.substr(0, eq);
  const std::string type = text.substr(eq + 1, colon - eq - 1);
  const std::string value = text.substr(colon + 1);
  if (m.key == "general.alignment")  // ggml lays the tensor data out by it: not a free key
    throw Error(what + ": general.alignment cannot be overridden");
  using Type = MetadataOverride::Type;
  const std::string not_one =
      what + ": '" + value + "' is not " + (type == "int" ? "an integer (int64)" : "a number");
  const auto whole = [&](size_t used) {
    if (value.empty() || std::isspace(static_cast<unsigned char>(value[0])) || used != value.size())
      throw Error(not_one);
  };
  try {
    size_t used = 0;
    if (type == "int") {
      m.type = Type::Int;
      m.int_value = std::stoll(value, &used);
      whole(used);
    } else if (type == "float") {
      m.type = Type::Float;
      m.float_value = std::stod(value, &used);
      whole(used);
      if (!std::isfinite(m.float_value) || std::fabs(m.float_value) > FLT_MAX)
        throw Error(what + ": " + value + " is not a finite float32");
    } else if (type == "bool") {
      m.type = Type::Bool;
      if (value != "true" && value != "false")
        throw Error(what + ": a bool is true or false, got '" + value + "'");
      m.bool_value = value == "true";
    } else if (type == "str") {
      m.type = Type::Str;
      m.str_value = value;
    } else {
      throw Error(what + ": TYPE '" + type + "' is not int, float, bool or str");
    }
  } catch (const std::logic_error&) {  // std::stoll / std::stod: not a number, or out of range
    throw Error(not_one);
  }
  // The keys the driver reads: a file that every command would refuse is refused here.
  if (m.key == model::keys::kDriverConstrain && m.type != Type::Bool)
    throw Error(what + ": " + model::keys::kDriverConstrain + " is a bool");
  if ((m.key == model::keys::kDriverMinChunk || m.key == model::keys::kDriverMaxChunk) &&
      (m.type != Type::Int || m.int_value < 1 || m.int_value > model::kMaxChunkActions))
    throw Error(what + ": " + m.key + " is an int in 1.." +
                std::to_string(model::kMaxChunkActions));
  return m;
}

std::optional<std::string> target_of(const QuantizeOptions& o, const std::string& name,
                                     size_t n_dims) {
  if (n_dims < 2) return std::nullopt;  // norms and biases stay as they are
  for (const auto& [pattern, target] : o.overrides) {
    std::regex re;
    try {
      re = std::regex(pattern);
    } catch (const std::regex_error& e) {
      throw Error("--tensor-type: bad regular expression '" + pattern + "': " + e.what());
    }
    if (std::regex_search(name, re)) return target;
  }
  const std::string base =
      o.fake ? o.fake->name() : (o.type < GGML_TYPE_COUNT ? ggml_type_name(o.type) : "");
  if (o.policy == Policy::Ffn && is_ffn(name)) return base;
  if (o.policy == Policy::AllLinear && is_linear(name)) return base;
  return std::nullopt;
}

QuantizeReport quantize_file(const QuantizeOptions& o, const QuantizeProgress& progress) {
  if (!o.fake && o.type >= GGML_TYPE_COUNT && o.policy != Policy::Custom)
    throw Error("quantize: --type or --fake is required");
  if (o.in_path == o.out_path) throw Error(o.out_path + ": output must differ from the input");
  model::GgufFile in(o.in_path);
  model::read_llm_config(in);  // an LLM file of a backbone, validated
  ImportanceMatrix imatrix;
  if (!o.imatrix_path.empty()) imatrix = load_imatrix(o.imatrix_path);
  const int threads = resolve_thread_count(o.threads);

  struct Job {
    const model::TensorInfo* info;
    std::optional<Grid> grid;  // fake target
    ggml_type out = GGML_TYPE_COUNT;
  };
  std::vector<Job> jobs;
  QuantizeReport report;
  for (const auto& t : in.tensors()) {
    Job job{&t, std::nullopt, t.type};
    if (auto target = target_of(o, t.name, t.shape.size())) {
      if (o.fake) {
        job.grid = parse_grid(*target, "--tensor-type " + t.name);
        job.out = GGML_TYPE_F16;
      } else {
        job.out = parse_weight_type(*target, "--tensor-type " + t.name);
      }
      const ggml_type encode_type =
          job.grid && job.grid->kind == GridKind::Ggml ? job.grid->ggml : job.out;
      if (t.shape[0] % ggml_blck_size(encode_type) != 0)
        throw Error(o.in_path + ": tensor '" + t.name + "' has rows of " +
                    std::to_string(t.shape[0]) + " values, not a multiple of " +
                    ggml_type_name(encode_type) + "'s block of " +
                    std::to_string(ggml_blck_size(encode_type)));
      if (ggml_quantize_requires_imatrix(encode_type) && !imatrix.count(t.name))
        throw Error("tensor '" + t.name + "': " + ggml_type_name(encode_type) +
                    " needs an importance matrix" +
                    (o.imatrix_path.empty() ? " (--imatrix FILE)"
                                            : " entry, absent from " + o.imatrix_path));
    }
    jobs.push_back(job);
  }

  if (o.dry_run) {
    for (const auto& j : jobs) {
      const model::TensorInfo& t = *j.info;
      int64_t nrows = 1;
      for (size_t i = 1; i < t.shape.size(); ++i) nrows *= t.shape[i];
      auto& part = report.parts[model::tensor_part(t.name)];
      part.before += t.bytes;
      part.after += ggml_row_size(j.out, t.shape[0]) * static_cast<uint64_t>(nrows);
      if (j.grid || j.out != t.type) ++report.tensors_changed;
    }
    report.file_before = std::filesystem::file_size(o.in_path);
    uint64_t delta_before = 0, delta_after = 0;
    for (const auto& [name, part] : report.parts)
      delta_before += part.before, delta_after += part.after;
    report.file_after =
        report.file_before - delta_before + delta_after;  // header and padding alike
    return report;
  }

  model::GgufWriter writer(o.out_path);
  gguf_set_kv(writer.meta(), in.raw());
  gguf_remove_key(writer.meta(), "edgevln.synth.recipe");  // no longer the synth's file
  writer.set_string("edgevln.quant.policy", policy_name(o.policy));
  if (o.fake)
    writer.set_string("edgevln.quant.fake_grid", o.fake->name());
  else if (o.type < GGML_TYPE_COUNT)
    writer.set_string("edgevln.quant.type", ggml_type_name(o.type));
  for (const auto& m : o.metadata) set_metadata(writer, m);
  for (const auto& j : jobs) writer.declare_tensor(j.info->name, j.out, j.info->shape);
  writer.write_header();

  RangeReader reader(o.in_path);
  size_t done = 0;
  std::vector<uint8_t> raw;
  for (const auto& j : jobs) {
    const model::TensorInfo& t = *j.info;
    const bool changes = j.grid || j.out != t.type;
    auto& part = report.parts[model::tensor_part(t.name)];
    part.before += t.bytes;
    writer.begin_tensor(t.name);
    const int64_t n_per_row = t.shape[0];
    int64_t nrows = 1;
    for (size_t i = 1; i < t.shape.size(); ++i) nrows *= t.shape[i];
    const size_t in_row = ggml_row_size(t.type, n_per_row);
    const int64_t chunk = std::max<int64_t>(
        1, (int64_t(32) << 20) / static_cast<int64_t>(std::max<size_t>(1, in_row)));
    const float* im = nullptr;
    if (auto it = imatrix.find(t.name); it != imatrix.end() && changes) {
      if (static_cast<int64_t>(it->second.size()) != n_per_row)
        throw Error(o.imatrix_path + ": entry '" + t.name + "' has " +
                    std::to_string(it->second.size()) + " values, expected " +
                    std::to_string(n_per_row));
      im = it->second.data();
    }
    uint64_t written = 0;
    for (int64_t r0 = 0; r0 < nrows; r0 += chunk) {
      const int64_t n = std::min(chunk, nrows - r0);
      raw.resize(static_cast<size_t>(n) * in_row);
      reader.read(t.offset + static_cast<uint64_t>(r0) * in_row, raw.data(), raw.size(), t.name);
      if (!changes) {
        writer.write_tensor_part(raw.data(), raw.size());
        written += raw.size();
        continue;
      }
      const size_t out_row = ggml_row_size(j.out, n_per_row);
      std::vector<uint8_t> out(static_cast<size_t>(n) * out_row);
      parallel_rows(n, threads, [&](int64_t a, int64_t m) {
        auto rows =
            model::decode_rows(t.type, raw.data() + static_cast<size_t>(a) * in_row, m, n_per_row);
        if (j.grid) fake_quantize_rows(*j.grid, rows.data(), m, n_per_row, im);
        const auto bytes =
            model::encode_rows(j.out, rows.data(), m, n_per_row, j.grid ? nullptr : im);
        std::copy(
            bytes.begin(), bytes.end(),
            out.begin() + static_cast<std::ptrdiff_t>(a) * static_cast<std::ptrdiff_t>(out_row));
      });
      writer.write_tensor_part(out.data(), out.size());
      written += out.size();
    }
    writer.end_tensor();
    part.after += written;
    if (changes) {
      ++report.tensors_changed;
      report.changed.push_back(
          t.name + ": " + ggml_type_name(t.type) + " -> " +
          (j.grid ? "F16 (" + j.grid->name() + " grid)" : ggml_type_name(j.out)));
    }
    if (progress) progress(t.name, ++done, jobs.size());
  }
  writer.finish();
  report.file_before = std::filesystem::file_size(o.in_path);
  report.file_after = std::filesystem::file_size(o.out_path);
  model::read_llm_config(model::GgufFile(o.out_path));
  return report;
}

}  // namespace edgevln::quant
