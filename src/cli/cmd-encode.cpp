#include <edgevln/edgevln.h>

#include <cstdio>

#include "cli/commands.h"
#include "common/npy.h"
#include "vision/image-io.h"

namespace edgevln::cli {

void add_encode_command(CLI::App& app) {
  auto* cmd = app.add_subcommand("encode", "Encode images into LLM embedding blocks (.npy)");
  auto vision = std::make_shared<std::string>();
  auto images = std::make_shared<std::vector<std::string>>();
  auto out = std::make_shared<std::string>();
  auto threads = std::make_shared<int>(0);
  cmd->add_option("--vision", *vision, "vision GGUF")->required();
  cmd->add_option("--image", *images, "JPEG or PNG images")->required();
  cmd->add_option("--out", *out, "write the blocks as float32 .npy [images, tokens, dim]");
  cmd->add_option("--threads", *threads, "CPU threads (0 = all)");
  cmd->callback([vision, images, out, threads] {
    RuntimeOptions runtime;
    runtime.threads = *threads;
    auto encoder = VisionEncoder::load(*vision, runtime);
    std::vector<float> all;
    for (const auto& path : *images) {
      VisionTiming timing;
      const auto tokens = encoder->encode(vision::load_image(path), &timing);
      all.insert(all.end(), tokens.begin(), tokens.end());
      std::printf("%s: %d tokens x %d, preprocess %.1f ms, tower+projector+pooling %.1f ms\n",
                  path.c_str(), encoder->tokens_per_frame(), encoder->embedding_dim(),
                  timing.preprocess_ms, timing.compute_ms);
    }
    if (!out->empty())
      save_npy(*out, all,
               {images->size(), static_cast<size_t>(encoder->tokens_per_frame()),
                static_cast<size_t>(encoder->embedding_dim())});
  });
}

}  // namespace edgevln::cli
