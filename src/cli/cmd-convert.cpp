#include <edgevln/edgevln.h>

#include <sys/resource.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>

#include "cli/commands.h"
#include "cli/data-dir.h"
#include "convert/convert.h"
#include "model/tensor-encode.h"

namespace edgevln::cli {

void add_convert_command(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "convert", "Convert a StreamVLN Hugging Face checkpoint to llm.gguf + vision.gguf");
  auto opts = std::make_shared<convert::ConvertOptions>();
  auto type = std::make_shared<std::string>("f16");
  auto print_map = std::make_shared<bool>(false);
  auto dry_run = std::make_shared<bool>(false);
  cmd->add_option("hf_dir", opts->hf_dir, "checkpoint folder (config.json, *.safetensors, ...)")
      ->required();
  cmd->add_option("--out", opts->out_dir, "output directory")->required();
  cmd->add_option("--type", *type, "matrix precision: f16, bf16 or f32 (norms, biases: f32)")
      ->capture_default_str();
  cmd->add_option("--vocab", opts->vocab_path,
                  "Qwen2 tokenizer GGUF (default: " + data_path_for_help(kQwen2VocabFile) + ")");
  cmd->add_flag("--print-map", *print_map, "print 'HF name -> GGUF name' for every tensor");
  cmd->add_flag("--check", *dry_run, "validate the checkpoint and print the plan; write nothing");
  cmd->callback([opts, type, print_map, dry_run] {
    opts->type = model::parse_ggml_type(*type, "--type");
    if (opts->vocab_path.empty()) opts->vocab_path = data_path(kQwen2VocabFile);
    const auto start = std::chrono::steady_clock::now();
    const bool tty = isatty(fileno(stderr));
    const auto progress = [tty](const std::string& name, size_t done, size_t total) {
      if (tty) {
        std::fprintf(stderr, "\r[%zu/%zu] %-40s", done, total, name.c_str());
        if (done == total) std::fprintf(stderr, "\n");
      } else if (done == total || done % 50 == 0) {
        std::fprintf(stderr, "[%zu/%zu] %s\n", done, total, name.c_str());
      }
    };
    const auto result =
        *dry_run ? convert::plan_conversion(*opts) : convert::convert_checkpoint(*opts, progress);
    for (const auto& w : result.warnings) std::fprintf(stderr, "warning: %s\n", w.c_str());
    if (*print_map) {
      for (const auto& m : result.mapping)
        std::printf("%s -> %s %s\n", m.hf_name.c_str(), m.gguf_name.c_str(),
                    ggml_type_name(m.type));
      for (const auto& d : result.dropped) std::printf("%s -> (dropped)\n", d.c_str());
    }
    if (*dry_run) {
      std::printf("checked %zu tensors (%zu dropped): OK\n", result.mapping.size(),
                  result.dropped.size());
      return;
    }
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    rusage usage{};
    getrusage(RUSAGE_SELF, &usage);
    std::printf("wrote %s (%.2f GB of tensors)\n%s (%.2f GB of tensors)\n", result.llm_path.c_str(),
                static_cast<double>(result.llm_bytes) / 1e9, result.vision_path.c_str(),
                static_cast<double>(result.vision_bytes) / 1e9);
    std::printf("%zu tensors, %zu dropped, %.1f s, peak RSS %.0f MB\n", result.mapping.size(),
                result.dropped.size(), seconds, static_cast<double>(usage.ru_maxrss) / 1024.0);
  });
}

}  // namespace edgevln::cli
