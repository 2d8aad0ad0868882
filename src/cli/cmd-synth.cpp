#include <edgevln/edgevln.h>

#include <unistd.h>

#include <cstdio>

#include "cli/commands.h"
#include "cli/data-dir.h"
#include "model/synth.h"
#include "model/tensor-encode.h"

namespace edgevln::cli {

void add_synth_command(CLI::App& app) {
  auto* cmd =
      app.add_subcommand("synth", "Write a synthetic backbone pair (llm.gguf, vision.gguf)");
  auto opts = std::make_shared<model::SynthOptions>();
  auto ffn = std::make_shared<std::string>("f16");
  auto weights = std::make_shared<std::string>("f16");
  cmd->add_option("--preset", opts->preset,
                  "tiny | micro | parity-small | parity-384 | streamvln-8b")
      ->capture_default_str();
  cmd->add_option("--ffn-type", *ffn, "ggml type of ffn_gate/up/down (f16, q8_0, iq4_nl, ...)")
      ->capture_default_str();
  cmd->add_option("--weight-type", *weights, "ggml type of every other matrix (f32, f16, bf16)")
      ->capture_default_str();
  cmd->add_option("--seed", opts->seed, "random seed")->capture_default_str();
  cmd->add_option("--llm-layers", opts->llm_layers, "override the preset's LLM depth");
  cmd->add_option("--vision-layers", opts->vision_layers, "override the preset's tower depth");
  cmd->add_option(
      "--vision-image-size", opts->vision_image_size,
      "override the preset's image size (random tower; pooled to ceil(grid/2)^2 tokens)");
  cmd->add_option("--vocab", opts->vocab_path,
                  "Qwen2 tokenizer GGUF (default: " + data_path_for_help(kQwen2VocabFile) + ")");
  cmd->add_flag("--tied-output", opts->tied_output, "no output.weight: the LM head is token_embd");
  cmd->add_option("--llm-init-std", opts->llm_init_std,
                  "standard deviation of the LLM's random matrices")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_flag("--llm-local-heads", opts->llm_local_heads,
                "the first KV group of every LLM layer starts attending to the latest ~20 "
                "positions (docs/training.md)");
  auto* position_std =
      cmd->add_option("--vision-position-std", opts->vision_position_std,
                      "standard deviation of the vision tower's position embedding")
          ->check(CLI::PositiveNumber)
          ->capture_default_str();
  auto tower = std::make_shared<std::string>("random");
  cmd->add_option("--vision-init", *tower,
                  "random: random tower and projector; structured: each token holds its image "
                  "region's low spatial frequencies per colour channel; located: the same, each "
                  "token's in its own slot of the row (docs/training.md)")
      ->check(CLI::IsMember({"random", "structured", "located"}))
      ->capture_default_str();
  auto parts = std::make_shared<std::string>("llm,vision");
  cmd->add_option("--parts", *parts, "which files to write: llm, vision or llm,vision")
      ->capture_default_str();
  cmd->add_option("--out", opts->out_dir, "output directory")->required();
  cmd->callback([opts, ffn, weights, parts, tower, position_std] {
    using VisionInit = model::SynthOptions::VisionInit;
    opts->vision_init = *tower == "structured" ? VisionInit::Structured
                        : *tower == "located"  ? VisionInit::Located
                                               : VisionInit::Random;
    if (opts->vision_init != VisionInit::Random && position_std->count() > 0)
      throw Error("--vision-position-std: only the random tower has a random position embedding");
    opts->write_llm = parts->find("llm") != std::string::npos;
    opts->write_vision = parts->find("vision") != std::string::npos;
    if (!opts->write_llm && !opts->write_vision)
      throw Error("--parts: expected llm, vision or llm,vision, got '" + *parts + "'");
    if (opts->write_llm && opts->vocab_path.empty()) opts->vocab_path = data_path(kQwen2VocabFile);
    opts->ffn_type = model::parse_ggml_type(*ffn, "--ffn-type");
    opts->weight_type = model::parse_ggml_type(*weights, "--weight-type");
    if (!model::is_float_type(opts->weight_type))
      throw Error("--weight-type: expected f32, f16 or bf16 (only FFN weights are quantized)");
    const auto result =
        model::synthesize_backbone(*opts, [](const std::string& name, size_t done, size_t total) {
          if (isatty(fileno(stderr))) {
            std::fprintf(stderr, "\r[%zu/%zu] %-40s", done, total, name.c_str());
            if (done == total) std::fprintf(stderr, "\n");
          } else if (done == total || done % 50 == 0) {
            std::fprintf(stderr, "[%zu/%zu] %s\n", done, total, name.c_str());
          }
        });
    std::printf("%s %s\n%s\n", result.reused ? "reused" : "wrote", result.llm_path.c_str(),
                result.vision_path.c_str());
  });
}

}  // namespace edgevln::cli
