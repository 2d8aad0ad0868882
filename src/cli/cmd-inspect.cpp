#include <cstdint>
#include <cstdio>

#include "cli/commands.h"
#include "model/backbone-format.h"
#include "model/gguf-file.h"
#include "model/inspect.h"
#include "model/weight-scan.h"
#include "stop/head-file.h"

namespace edgevln::cli {

namespace {

bool is_stop_head(const std::string& path) {
  try {
    return model::GgufFile(path).get_string_or("general.architecture", "") == "edgevln-stop-head";
  } catch (const Error&) {
    return false;  // inspect_files reports what is wrong with it
  }
}

}  // namespace

void add_inspect_command(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "inspect", "Describe backbone and stop-head GGUF files and check that they fit together");
  auto paths = std::make_shared<std::vector<std::string>>();
  cmd->add_option("files", *paths, "LLM, vision and/or stop-head GGUF files")->required();
  auto check_weights = std::make_shared<bool>(false);
  cmd->add_flag("--check-weights", *check_weights,
                "read every tensor and refuse one holding NaN or Inf (reading a file is "
                "otherwise a scan of its small tensors only)");
  cmd->callback([paths, check_weights] {
    std::vector<std::string> backbone, heads;
    for (const auto& p : *paths) (is_stop_head(p) ? heads : backbone).push_back(p);
    std::vector<std::string> errors;
    if (!backbone.empty()) {
      const auto report = model::inspect_files(backbone);
      std::fputs(report.text.c_str(), stdout);
      errors = report.errors;
    }
    for (const auto& head : heads) {
      try {
        std::fputs(stop::describe_head_file(head).c_str(), stdout);
        const stop::HeadConfig c = stop::read_head_file(head).config;
        int llm_width = 0, llm_layers = 0, tower_width = 0;
        for (const auto& p : backbone) {
          const model::GgufFile file(p);
          const std::string arch = file.get_string_or("general.architecture", "");
          if (arch == "qwen2") {
            const model::LlmConfig l = model::read_llm_config(file);
            llm_width = static_cast<int>(l.n_embd);
            llm_layers = static_cast<int>(l.n_layer);
          } else if (arch == "clip") {
            tower_width = static_cast<int>(model::read_vision_config(file).width);
          }
        }
        if (llm_width > 0 && tower_width > 0) {
          stop::check_head_fits(c, head, llm_width, llm_layers, tower_width);
          std::printf("head fits the backbone\n");
        }
      } catch (const Error& e) {
        errors.push_back(e.what());
      }
    }
    if (*check_weights && errors.empty()) {
      for (const auto& p : *paths) {
        try {
          const model::GgufFile file(p);
          const int scanned = model::require_finite_weights(file, INT64_MAX);
          std::printf("%s: %d tensors read, every value finite\n", p.c_str(), scanned);
        } catch (const Error& e) {
          errors.push_back(e.what());
        }
      }
    }
    for (const auto& line : errors) std::fprintf(stderr, "error: %s\n", line.c_str());
    if (!errors.empty()) g_exit_status = 1;
  });
}

}  // namespace edgevln::cli
