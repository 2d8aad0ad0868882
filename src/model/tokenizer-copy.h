// Qwen2 tokenizer metadata from a tokenizer GGUF (llama.cpp's models/ggml-vocab-qwen2.gguf, which
// the CLI finds in its data folder) into a writer, padded to the model's vocabulary as Hugging
// Face's converter does, with unused [PADn] tokens.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <utility>

namespace edgevln::model {
class GgufWriter;
}

namespace edgevln::model {

// `extra`: id -> (text, special) for checkpoint-added tokens in padding slots (e.g. StreamVLN's
// <image>, <memory>); they replace [PADn] there, typed CONTROL or USER_DEFINED.
void copy_qwen2_tokenizer(GgufWriter& writer, const std::string& vocab_path, uint32_t n_vocab,
                          const std::map<int64_t, std::pair<std::string, bool>>& extra = {});

// `path` itself; throws naming `who` when it is empty: the library has no default tokenizer.
const std::string& required_vocab_path(const std::string& path, const std::string& who);

}  // namespace edgevln::model
