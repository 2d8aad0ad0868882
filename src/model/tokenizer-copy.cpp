#include "model/tokenizer-copy.h"

#include <edgevln/edgevln.h>

#include <vector>

#include "gguf.h"
#include "model/gguf-file.h"
#include "model/gguf-writer.h"

namespace edgevln::model {

const std::string& required_vocab_path(const std::string& path, const std::string& who) {
  if (path.empty())
    throw Error(who +
                ": no Qwen2 tokenizer GGUF given (vocab_path is empty; the edgevln command "
                "takes --vocab, default its data folder's ggml-vocab-qwen2.gguf)");
  return path;
}

void copy_qwen2_tokenizer(GgufWriter& writer, const std::string& vocab_path, uint32_t n_vocab,
                          const std::map<int64_t, std::pair<std::string, bool>>& extra) {
  GgufFile vocab(vocab_path);
  if (!vocab.has_key("tokenizer.ggml.tokens"))
    throw Error(vocab_path + ": missing key 'tokenizer.ggml.tokens' (expected a tokenizer GGUF)");
  gguf_context* src = vocab.raw();
  gguf_context* dst = writer.meta();
  for (int64_t i = 0; i < gguf_get_n_kv(src); ++i) {
    const std::string key = gguf_get_key(src, i);
    if (key.rfind("tokenizer.", 0) != 0) continue;
    if (key == "tokenizer.ggml.tokens" || key == "tokenizer.ggml.token_type") continue;
    const auto type = gguf_get_kv_type(src, i);
    if (type == GGUF_TYPE_STRING) {
      gguf_set_val_str(dst, key.c_str(), gguf_get_val_str(src, i));
    } else if (type == GGUF_TYPE_UINT32) {
      gguf_set_val_u32(dst, key.c_str(), gguf_get_val_u32(src, i));
    } else if (type == GGUF_TYPE_BOOL) {
      gguf_set_val_bool(dst, key.c_str(), gguf_get_val_bool(src, i));
    } else if (type == GGUF_TYPE_ARRAY && gguf_get_arr_type(src, i) == GGUF_TYPE_STRING) {
      std::vector<const char*> items(gguf_get_arr_n(src, i));
      for (size_t k = 0; k < items.size(); ++k) items[k] = gguf_get_arr_str(src, i, k);
      gguf_set_arr_str(dst, key.c_str(), items.data(), items.size());
    }
  }
  const int64_t tokens_id = gguf_find_key(src, "tokenizer.ggml.tokens");
  const int64_t types_id = gguf_find_key(src, "tokenizer.ggml.token_type");
  const size_t n_tokens = gguf_get_arr_n(src, tokens_id);
  if (n_tokens > n_vocab)
    throw Error(vocab_path + ": tokenizer holds " + std::to_string(n_tokens) +
                " tokens, more than the model's vocabulary of " + std::to_string(n_vocab));
  std::vector<std::string> texts(n_vocab);
  std::vector<int32_t> types(n_vocab, 5 /* UNUSED */);
  const auto* src_types = static_cast<const int32_t*>(gguf_get_arr_data(src, types_id));
  for (size_t k = 0; k < n_vocab; ++k) {
    if (auto it = extra.find(static_cast<int64_t>(k)); it != extra.end()) {
      texts[k] = it->second.first;  // a checkpoint-added token in a padding slot
      types[k] = it->second.second ? 3 /* CONTROL */ : 4 /* USER_DEFINED */;
    } else if (k < n_tokens) {
      texts[k] = gguf_get_arr_str(src, tokens_id, k);
      types[k] = src_types[k];
    } else {
      texts[k] = "[PAD" + std::to_string(k) + "]";
    }
  }
  std::vector<const char*> tokens(n_vocab);
  for (size_t k = 0; k < n_vocab; ++k) tokens[k] = texts[k].c_str();
  gguf_set_arr_str(dst, "tokenizer.ggml.tokens", tokens.data(), tokens.size());
  gguf_set_arr_data(dst, "tokenizer.ggml.token_type", GGUF_TYPE_INT32, types.data(), types.size());
}

}  // namespace edgevln::model
