#include "model/inspect.h"

#include <edgevln/edgevln.h>

#include <cstring>
#include <map>
#include <memory>
#include <sstream>

#include "common/backend-log.h"
#include "llama.h"
#include "model/backbone-format.h"
#include "model/gguf-file.h"

namespace edgevln::model {

const std::vector<ActionToken>& streamvln_action_tokens() {
  static const std::vector<ActionToken> tokens = {
      {"\xE2\x86\x91", 76286},  // ↑
      {"\xE2\x86\x90", 71858},  // ←
      {"\xE2\x86\x92", 51018},  // →
      {"STOP", 50669},         {"<|im_end|>", 151645},
  };
  return tokens;
}

namespace {

struct PartStats {
  uint64_t bytes = 0, params = 0;
  std::map<std::string, int> types;
};

std::string human_bytes(uint64_t bytes) {
  std::ostringstream out;
  out.precision(3);
  if (bytes >= (1ull << 30))
    out << static_cast<double>(bytes) / 1e9 << " GB";
  else if (bytes >= (1ull << 20))
    out << static_cast<double>(bytes) / 1e6 << " MB";
  else
    out << bytes << " B";
  return out.str();
}

void describe_parts(const GgufFile& file, std::ostream& out) {
  std::map<std::string, PartStats> parts;
  for (const auto& t : file.tensors()) {
    auto& part = parts[tensor_part(t.name)];
    part.bytes += t.bytes;
    uint64_t n = 1;
    for (auto d : t.shape) n *= static_cast<uint64_t>(d);
    part.params += n;
    part.types[ggml_type_name(t.type)]++;
  }
  uint64_t total = 0;
  for (const auto& [name, part] : parts) {
    out << "  " << name << ": " << part.params << " params, " << human_bytes(part.bytes) << " (";
    bool first = true;
    for (const auto& [type, count] : part.types) {
      out << (first ? "" : ", ") << type << " x" << count;
      first = false;
    }
    out << ")\n";
    total += part.bytes;
  }
  out << "  total tensor bytes: " << human_bytes(total) << "\n";
}

// Checks with llama.cpp's own tokenizer that every action string is exactly one token.
void check_action_tokens(const std::string& path, std::ostream& out,
                         std::vector<std::string>& errors) {
  install_backend_log_filter();
  llama_model_params params = llama_model_default_params();
  params.vocab_only = true;
  llama_model* model = llama_model_load_from_file(path.c_str(), params);
  if (!model) {
    errors.push_back(path + ": tokenizer: llama.cpp could not load the vocabulary");
    return;
  }
  const llama_vocab* vocab = llama_model_get_vocab(model);
  out << "  tokenizer: " << llama_vocab_n_tokens(vocab) << " tokens; action tokens:";
  for (const auto& action : streamvln_action_tokens()) {
    int32_t ids[8];
    const int n = llama_tokenize(vocab, action.text, static_cast<int32_t>(std::strlen(action.text)),
                                 ids, 8, false, true);
    if (n != 1 || ids[0] != action.id) {
      errors.push_back(path + ": tokenizer: '" + action.text + "' should be the single token " +
                       std::to_string(action.id) + " (StreamVLN's action vocabulary)");
    } else {
      out << " " << action.text << "=" << action.id;
    }
  }
  out << "\n";
  llama_model_free(model);
}

}  // namespace

InspectReport inspect_files(const std::vector<std::string>& paths) {
  InspectReport report;
  std::ostringstream out;
  std::unique_ptr<LlmConfig> llm;
  std::unique_ptr<VisionConfig> vision;
  std::string llm_path, vision_path;
  for (const auto& path : paths) {
    try {
      GgufFile file(path);
      const std::string arch = file.get_string("general.architecture");
      out << path << ": " << arch << ", " << file.tensors().size() << " tensors\n";
      if (arch == "qwen2") {
        const LlmConfig c = read_llm_config(file);
        out << "  LLM: " << c.n_layer << " layers, hidden " << c.n_embd << ", FFN " << c.n_ff
            << ", heads " << c.n_head << "/" << c.n_head_kv << " (head dim " << c.n_embd / c.n_head
            << "), vocab " << c.n_vocab << ", RMSNorm eps " << c.rms_eps << ", RoPE theta "
            << c.rope_theta << "\n";
        const TrainedDecoding d = read_trained_decoding(file);
        if (d.constrain_to_actions || d.min_chunk_actions || d.max_chunk_actions) {
          const auto number = [](const std::optional<int>& v) {
            return v ? std::to_string(*v) : std::string("unset");
          };
          out << "  answer decoding (edgevln.driver keys): constrain "
              << (d.constrain_to_actions ? (*d.constrain_to_actions ? "true" : "false") : "unset")
              << ", chunks " << number(d.min_chunk_actions) << ".." << number(d.max_chunk_actions)
              << " actions\n";
        } else {
          out << "  answer decoding: no edgevln.driver keys (plain greedy unless --constrain)\n";
        }
        describe_parts(file, out);
        check_action_tokens(path, out, report.errors);
        llm = std::make_unique<LlmConfig>(c);
        llm_path = path;
      } else if (arch == "clip") {
        const VisionConfig c = read_vision_config(file);
        out << "  vision: image " << c.image_size << ", patch " << c.patch_size << " (grid "
            << c.patch_grid() << "x" << c.patch_grid() << "), width " << c.width << ", FFN "
            << c.n_ff << ", heads " << c.n_head << ", layers " << c.feature_layer << " used of "
            << c.n_layer_stored << " stored, tower GELU " << c.tower_gelu << "\n"
            << "  projector: mlp2x_gelu " << c.width << " -> " << c.projector_hidden << " -> "
            << c.projection_dim << " (GELU " << c.projector_gelu << "); pooling " << c.pooling_mode
            << " " << c.patch_grid() << "x" << c.patch_grid() << " -> " << c.pooled_grid << "x"
            << c.pooled_grid << " = " << c.tokens_per_frame() << " tokens/frame\n";
        if (file.has_key("edgevln.train.vision"))
          out << "  trained by train-vision: " << file.get_string("edgevln.train.vision") << "\n";
        describe_parts(file, out);
        vision = std::make_unique<VisionConfig>(c);
        vision_path = path;
      } else {
        report.errors.push_back(path + ": general.architecture: '" + arch +
                                "' is neither 'qwen2' (LLM) nor 'clip' (vision)");
      }
    } catch (const Error& e) {
      report.errors.push_back(e.what());
    }
  }
  if (llm && vision) {
    const std::string mismatch =
        backbone_pair_mismatch(llm_path, llm->n_embd, vision_path, vision->projection_dim);
    if (!mismatch.empty())
      report.errors.push_back(mismatch);
    else
      out << "pair: " << llm_path << " + " << vision_path << " fit (" << vision->tokens_per_frame()
          << " tokens of " << llm->n_embd << " per frame)\n";
  }
  report.text = out.str();
  return report;
}

}  // namespace edgevln::model
