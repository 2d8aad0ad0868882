#include <cstdio>

#include "cli/commands.h"
#include "cli/turn-runner.h"
#include "vision/image-io.h"

namespace edgevln::cli {

void add_turn_command(CLI::App& app) {
  auto* cmd = app.add_subcommand("turn", "Run one StreamVLN first turn on real images");
  struct Args {
    std::string model, vision, instruction, image, dump;
    std::vector<std::string> memory;
    int tap_layer = -1, max_tokens = 32, context = 4096, threads = 0;
    bool exact_attention = false;
  };
  auto a = std::make_shared<Args>();
  cmd->add_option("--model", a->model, "LLM GGUF")->required();
  cmd->add_option("--vision", a->vision, "vision GGUF")->required();
  cmd->add_option("--instruction", a->instruction, "navigation instruction")->required();
  cmd->add_option("--image", a->image, "current frame (JPEG/PNG)")->required();
  cmd->add_option("--memory", a->memory, "memory frames, oldest first");
  cmd->add_option("--tap-layer", a->tap_layer, "HF hidden_states index to tap (-1 = none)");
  cmd->add_option("--dump", a->dump, "write the prompt, logits and tapped rows to this folder");
  cmd->add_option("--max-tokens", a->max_tokens, "generation limit")->capture_default_str();
  cmd->add_option("--context", a->context, "KV cache tokens")->capture_default_str();
  cmd->add_option("--threads", a->threads, "CPU threads (0 = all)");
  cmd->add_flag("--exact-attention", a->exact_attention,
                "F32 KV cache, no flash attention (parity checks)");
  cmd->callback([a] {
    RuntimeOptions runtime;
    runtime.threads = a->threads;
    LanguageModel::Options llm_options;
    llm_options.context = a->context;
    if (a->tap_layer != -1) llm_options.tap_layers = {a->tap_layer};
    llm_options.exact_attention = a->exact_attention;
    auto llm = LanguageModel::load(a->model, llm_options, runtime);
    auto vision = VisionEncoder::load(a->vision, runtime);
    std::vector<Image> memory;
    for (const auto& path : a->memory) memory.push_back(vision::load_image(path));
    const auto report =
        run_first_turn(*llm, *vision, a->instruction, memory, vision::load_image(a->image),
                       a->tap_layer != -1, a->max_tokens);
    print_turn(report);
    if (!a->dump.empty()) dump_turn(report, *llm, a->dump);
  });
}

}  // namespace edgevln::cli
