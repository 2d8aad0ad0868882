// `edgevln quantize`: an LLM GGUF -> the same file with chosen tensors re-encoded to a ggml
// type (native) or rounded to a grid and stored at F16 (fake). Every other tensor's bytes are
// copied unchanged; tensors are streamed in chunks.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "ggml.h"
#include "quant/grids.h"

namespace edgevln::quant {

enum class Policy { Ffn, AllLinear, Custom };
Policy parse_policy(const std::string& name);
const char* policy_name(Policy policy);

// --override-kv KEY=TYPE:VALUE, llama-quantize's syntax: TYPE is int, float, bool (true|false)
// or str. Set in the output after the input's keys are copied, so it adds or replaces a key.
struct MetadataOverride {
  enum class Type { Int, Float, Bool, Str };
  std::string key;
  Type type = Type::Str;
  int64_t int_value = 0;
  double float_value = 0;
  bool bool_value = false;
  std::string str_value;
};
MetadataOverride parse_metadata_override(const std::string& text);

struct QuantizeOptions {
  std::string in_path, out_path;
  ggml_type type = GGML_TYPE_COUNT;  // native target; ignored with `fake`
  Policy policy = Policy::Ffn;
  // --tensor-type REGEX=T, first match wins (std::regex_search on the GGUF name); T is a ggml
  // type, or with `fake` a grid name. Applied on top of the policy; 1-D tensors never change.
  std::vector<std::pair<std::string, std::string>> overrides;
  std::optional<Grid> fake;
  std::vector<MetadataOverride> metadata;
  std::string imatrix_path;
  int threads = 0;       // 0 = hardware concurrency
  bool dry_run = false;  // compute the bytes of every part, write nothing
};

struct PartBytes {
  uint64_t before = 0, after = 0;
};

struct QuantizeReport {
  std::map<std::string, PartBytes> parts;  // by tensor_part(): llm.ffn, llm.attention, ...
  uint64_t file_before = 0, file_after = 0;
  size_t tensors_changed = 0;
  std::vector<std::string> changed;  // "name: F16 -> Q4_0"
};

using QuantizeProgress = std::function<void(const std::string& tensor, size_t done, size_t total)>;

// The target of one tensor under the options: empty when it is copied unchanged.
std::optional<std::string> target_of(const QuantizeOptions& options, const std::string& name,
                                     size_t n_dims);

QuantizeReport quantize_file(const QuantizeOptions& options, const QuantizeProgress& progress = {});

}  // namespace edgevln::quant
