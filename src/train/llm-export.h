// Writes trained weights as an LLM GGUF that llama.cpp (and LanguageModel) loads: the init
// file's metadata, tokenizer included, with the trained tensors in chosen types.
#pragma once

#include <string>

#include "ggml.h"
#include "model/gguf-file.h"
#include "train/llm-weights.h"
#include "train/reference-model.h"

namespace edgevln::train {

struct ExportOptions {
  // Q4_0 keeps the 152064-row table of a tied tiny model under 25 MB; get_rows reads it as is.
  ggml_type embedding_type = GGML_TYPE_Q4_0;
  ggml_type weight_type = GGML_TYPE_F32;  // every other matrix; norms and biases stay F32
  // The answer decoding the training sequences teach, written as the edgevln.driver.* keys so
  // that every command running the file decodes that way without flags.
  DriverOptions decoding = reference_driver_options();
};

void export_llm_gguf(const model::GgufFile& init, const LlmWeights& weights,
                     const std::string& path, const ExportOptions& options, int64_t step);

}  // namespace edgevln::train
