// Shared test helpers: a scratch folder and the tiny synthetic backbone, made once and reused.
#pragma once

#include <edgevln/edgevln.h>

#include <cstdlib>
#include <filesystem>
#include <functional>
#include <string>

#include "eval/episode-generator.h"
#include "ggml-cpu.h"
#include "model/synth.h"

namespace edgevln::test {

inline std::string scratch_dir(const std::string& name) {
  const char* root = std::getenv("EDGEVLN_TEST_TMP");
  std::filesystem::path dir = std::filesystem::path(root ? root : "/tmp/edgevln-test") / name;
  std::filesystem::create_directories(dir);
  return dir.string();
}

// The message of the edgevln::Error `f` throws, or "(no error)".
inline std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

// How much larger than F16 storage alone the error of ggml's CPU F16 matrix products is on this
// CPU: they round their inputs to F16 everywhere, and where ggml uses FP16 vector arithmetic
// (aarch64 with +fp16, the Orin's Cortex-A78AE: ggml_cpu_has_fp16_va) they also accumulate in
// F16 (measured under emulation: docs/results.md, "Other machines").
inline double f16_product_error_scale() {
  return ggml_cpu_has_fp16_va() ? 4.0 : 1.0;
}

// The Qwen2 tokenizer GGUF that synth and convert copy (llama.cpp's models/ggml-vocab-qwen2.gguf,
// from the build: tests/CMakeLists.txt).
inline std::string qwen2_vocab() {
  return EDGEVLN_TEST_QWEN2_VOCAB;
}

// `count` procedural episodes of `split` (+ ground truth) written to scratch folder `dir`.
inline std::string episodes_file(const std::string& split, int count, uint64_t seed,
                                 const std::string& dir) {
  const std::string path = scratch_dir(dir) + "/" + split + ".json.gz";
  eval::EpisodesOptions g;
  g.split = split;
  g.count = count;
  g.seed = seed;
  g.out_path = path;
  g.progress = false;
  eval::write_episode_files(g);
  return path;
}

inline model::SynthResult tiny_backbone() {
  model::SynthOptions options;
  options.vocab_path = qwen2_vocab();
  options.preset = "tiny";
  options.seed = 1;
  options.out_dir = scratch_dir("tiny-backbone");
  return model::synthesize_backbone(options);
}

}  // namespace edgevln::test
