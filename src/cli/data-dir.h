// Where the `edgevln` executable finds the shipped data (reference-model/, bench-episode/, the
// Qwen2 tokenizer):
// $EDGEVLN_DATA_DIR when set, else share/edgevln of its own install prefix, the folder
// ../share/edgevln beside the executable's folder. A build tree is laid out the same way:
// BUILD/share/edgevln links to the source data/.
#pragma once

#include <string>

namespace edgevln::cli {

// `name` inside the data folder, canonical; throws Error naming the paths tried (and that
// EDGEVLN_DATA_DIR overrides) where the folder or `name` in it is missing.
std::string data_path(const std::string& name);

// For a --help default: data_path(name), or where it was looked for and "not found".
std::string data_path_for_help(const std::string& name);

// The Qwen2 tokenizer that synth and convert copy into LLM files: llama.cpp's
// models/ggml-vocab-qwen2.gguf, installed into the data folder (cmake/install.cmake).
inline constexpr const char* kQwen2VocabFile = "ggml-vocab-qwen2.gguf";

}  // namespace edgevln::cli
