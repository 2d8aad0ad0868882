// A Hugging Face checkpoint folder's JSON files: config.json and generation_config.json
// (convert::read_checkpoint_config), the tokenizer files (read_checkpoint_tokenizer) and
// model.safetensors.index.json (convert::SafetensorsCheckpoint). The input's first byte picks
// the file the rest becomes (byte % 6, so the digits '0'..'5' name them in the corpus); the
// other files are a small valid checkpoint's.
#include <array>
#include <cstdint>
#include <string>

#include "convert/hf-config.h"
#include "convert/safetensors.h"
#include "fuzz-support.h"

using namespace edgevln;

namespace {

const std::array<const char*, 6> kFiles = {
    "config.json",    "generation_config.json", "vocab.json",
    "tokenizer.json", "tokenizer_config.json",  "model.safetensors.index.json"};

const char* const kConfig =
    R"({"hidden_size": 8, "intermediate_size": 16, "num_hidden_layers": 1,
        "num_attention_heads": 2, "num_key_value_heads": 1, "vocab_size": 4,
        "torch_dtype": "float32", "mm_hidden_size": 8,
        "vision_config": {"hidden_size": 8, "intermediate_size": 16, "num_attention_heads": 2,
                          "num_hidden_layers": 2, "image_size": 28, "patch_size": 14}})";
const char* const kShard = "model-00001-of-00001.safetensors";

// A one-tensor shard the index may name: 2 F32 values.
std::string tiny_shard() {
  const std::string header = R"({"w":{"dtype":"F32","shape":[2],"data_offsets":[0,8]}})";
  std::string bytes(8, '\0');
  for (size_t k = 0; k < 8; ++k) bytes[k] = static_cast<char>((header.size() >> (8 * k)) & 0xFF);
  return bytes + header + std::string(8, '\0');
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const std::string& dir = fuzz::input_dir();
  static const bool shard_written = [&] {
    fuzz::write_file(dir + "/" + kShard, tiny_shard());
    return true;
  }();
  (void)shard_written;
  const size_t which = data[0] % kFiles.size();
  for (size_t k = 0; k < kFiles.size(); ++k) fuzz::remove_file(dir + "/" + kFiles[k]);
  if (which != 0) fuzz::write_file(dir + "/config.json", std::string_view(kConfig));
  fuzz::write_file(dir + "/" + kFiles[which], data + 1, size - 1);

  fuzz::expect_clean([&] { (void)convert::read_checkpoint_config(dir); });
  fuzz::expect_clean([&] { (void)convert::read_checkpoint_tokenizer(dir); });
  if (which == 5) fuzz::expect_clean([&] { (void)convert::SafetensorsCheckpoint(dir); });
  return 0;
}
