#include <edgevln/edgevln.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "convert/convert.h"
#include "convert/safetensors.h"
#include "gguf.h"
#include "hf-fixture.h"
#include "model/backbone-format.h"
#include "model/gguf-file.h"
#include "model/synth.h"
#include "model/tensor-encode.h"
#include "test-support.h"

using namespace edgevln;
namespace fs = std::filesystem;

namespace {

const std::vector<std::string>& base_vocab() {
  static const std::vector<std::string> tokens = [] {
    model::GgufFile vocab(test::qwen2_vocab());
    gguf_context* g = vocab.raw();
    const int64_t id = gguf_find_key(g, "tokenizer.ggml.tokens");
    const int64_t types = gguf_find_key(g, "tokenizer.ggml.token_type");
    const auto* t = static_cast<const int32_t*>(gguf_get_arr_data(g, types));
    std::vector<std::string> out;
    for (size_t i = 0; i < gguf_get_arr_n(g, id); ++i)
      if (t[i] == 1) out.push_back(gguf_get_arr_str(g, id, i));  // NORMAL: vocab.json's part
    return out;
  }();
  return tokens;
}

std::string write_fixture(const std::string& name, const test::HfFixture& fixture) {
  const std::string dir = test::scratch_dir("convert/" + name);
  fixture.write(dir + "/hf", base_vocab());
  return dir;
}

convert::ConvertResult run(const std::string& dir, ggml_type type = GGML_TYPE_F32) {
  convert::ConvertOptions o;
  o.vocab_path = test::qwen2_vocab();
  o.hf_dir = dir + "/hf";
  o.out_dir = dir + "/out";
  o.type = type;
  return convert::convert_checkpoint(o);
}

std::string error_of(const std::string& dir) {
  try {
    run(dir);
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

std::vector<float> tensor_f32(const model::GgufFile& f, const std::string& name) {
  const model::TensorInfo* t = f.find_tensor(name);
  EXPECT_NE(t, nullptr) << name;
  std::vector<uint8_t> raw(t->bytes);
  f.read_tensor_data(*t, raw.data());
  int64_t rows = 1;
  for (size_t i = 1; i < t->shape.size(); ++i) rows *= t->shape[i];
  return model::decode_rows(t->type, raw.data(), rows, t->shape[0]);
}

}  // namespace

TEST(Safetensors, Bf16IsTheUpperHalfOfAFloat) {
  EXPECT_EQ(convert::bf16_bits_to_f32(0x3f80), 1.0f);
  EXPECT_EQ(convert::bf16_bits_to_f32(0xc000), -2.0f);
  EXPECT_EQ(convert::bf16_bits_to_f32(0x0001), 0x1.0p-133f);  // subnormal kept exactly
  EXPECT_TRUE(std::isinf(convert::bf16_bits_to_f32(0x7f80)));
}

TEST(Convert, WritesTheBackbonePairFromAShardedBf16Checkpoint) {
  test::HfFixture fx;
  // StreamVLN adds <image> and <memory> after <|im_end|>: slots the Qwen2 GGUF pads.
  const size_t n_gguf = 151646;
  fx.added_tokens = {{151643, "<|endoftext|>"}, {151644, "<|im_start|>"}, {151645, "<|im_end|>"},
                     {151646, "<image>"}, {151647, "<memory>"}};
  const auto dir = write_fixture("full", fx);
  const auto result = run(dir);
  model::GgufFile llm(result.llm_path), vision(result.vision_path);
  const auto lc = model::read_llm_config(llm);
  const auto vc = model::read_vision_config(vision);
  EXPECT_EQ(lc.n_vocab, fx.vocab);  // padded beyond the tokenizer
  EXPECT_EQ(lc.n_layer, fx.layers);
  EXPECT_EQ(lc.rope_theta, 1e6f);
  EXPECT_EQ(vc.n_layer_stored, 2u);  // the checkpoint's last tower layer is dropped
  EXPECT_EQ(vc.feature_layer, 2u);
  EXPECT_EQ(vision.find_tensor("v.blk.2.attn_q.weight"), nullptr);
  EXPECT_EQ(vision.find_tensor("v.post_ln.weight"), nullptr);
  EXPECT_NE(llm.find_tensor("blk.1.attn_k.bias"), nullptr);  // llama.cpp would run without it
  EXPECT_FLOAT_EQ(llm.get_f32(convert::keys::kRepetitionPenalty), 1.05f);
  EXPECT_FLOAT_EQ(llm.get_f32(convert::keys::kTopP), 0.8f);
  // Added tokens beyond the Qwen2 GGUF fill their padded slots; the rest are [PADn].
  gguf_context* g = llm.raw();
  const int64_t tok = gguf_find_key(g, "tokenizer.ggml.tokens");
  EXPECT_STREQ(gguf_get_arr_str(g, tok, n_gguf), "<image>");
  EXPECT_STREQ(gguf_get_arr_str(g, tok, n_gguf + 1), "<memory>");
  EXPECT_EQ(std::string(gguf_get_arr_str(g, tok, fx.vocab - 1)),
            "[PAD" + std::to_string(fx.vocab - 1) + "]");
  // Values: bf16 converted exactly, layout unchanged (HF [out, in] = ggml [in, out]).
  const auto k = tensor_f32(llm, "blk.1.attn_k.weight");
  const std::string hf = "model.layers.1.self_attn.k_proj.weight";
  for (size_t i = 0; i < k.size(); ++i)
    ASSERT_EQ(k[i], convert::bf16_bits_to_f32(test::bf16_of(test::HfFixture::value(hf, i)))) << i;
  EXPECT_EQ(llm.find_tensor("blk.1.attn_k.weight")->shape, (std::vector<int64_t>{8, 4}));
  const auto patch = vision.find_tensor("v.patch_embd.weight");
  EXPECT_EQ(patch->shape, (std::vector<int64_t>{14, 14, 3, 8}));
  EXPECT_EQ(patch->type, GGML_TYPE_F32);
  // Tensor names agree with the mapping function and the dropped list names layer 2.
  for (const auto& m : result.mapping)
    if (m.gguf_name != "output.weight" || m.hf_name == "lm_head.weight") {
      EXPECT_EQ(convert::gguf_name_for(m.hf_name, 2), m.gguf_name) << m.hf_name;
    }
  size_t dropped_layer = 0;
  for (const auto& d : result.dropped) dropped_layer += d.find("encoder.layers.2.") != std::string::npos;
  EXPECT_EQ(dropped_layer, 16u);
}

TEST(Convert, PrecisionChoiceAppliesToMatricesOnly) {
  const auto dir = write_fixture("types", test::HfFixture{});
  for (ggml_type type : {GGML_TYPE_F16, GGML_TYPE_BF16}) {
    const auto result = run(dir, type);
    model::GgufFile llm(result.llm_path), vision(result.vision_path);
    EXPECT_EQ(llm.find_tensor("blk.0.ffn_up.weight")->type, type);
    EXPECT_EQ(llm.find_tensor("token_embd.weight")->type, type);
    EXPECT_EQ(llm.find_tensor("blk.0.attn_norm.weight")->type, GGML_TYPE_F32);
    EXPECT_EQ(llm.find_tensor("blk.0.attn_q.bias")->type, GGML_TYPE_F32);
    EXPECT_EQ(vision.find_tensor("mm.2.weight")->type, type);
    if (type == GGML_TYPE_BF16) {  // bf16 -> bf16 keeps every bit
      const auto up = tensor_f32(llm, "blk.0.ffn_up.weight");
      for (size_t i = 0; i < up.size(); ++i)
        ASSERT_EQ(up[i], convert::bf16_bits_to_f32(test::bf16_of(
                             test::HfFixture::value("model.layers.0.mlp.up_proj.weight", i))));
    }
  }
  convert::ConvertOptions o;
  o.vocab_path = test::qwen2_vocab();
  o.hf_dir = dir + "/hf";
  o.out_dir = dir + "/q";
  o.type = GGML_TYPE_Q4_0;
  EXPECT_THROW(convert::convert_checkpoint(o), Error);
}

TEST(Convert, AbsentOptionalPiecesUseDefaults) {
  test::HfFixture fx;
  fx.generation = false;
  fx.tokenizer = false;
  fx.post_layernorm = false;
  fx.sharded = false;
  fx.stored_vision_layers = 2;  // already without the deleted layer
  fx.lm_head = false;
  fx.tied = true;
  const auto dir = write_fixture("optional", fx);
  const auto result = run(dir);
  model::GgufFile llm(result.llm_path), vision(result.vision_path);
  EXPECT_FLOAT_EQ(llm.get_f32(convert::keys::kRepetitionPenalty), 1.0f);
  EXPECT_FALSE(llm.has_key(convert::keys::kTopP));
  EXPECT_EQ(model::read_vision_config(vision).n_layer_stored, 2u);
  EXPECT_EQ(tensor_f32(llm, "output.weight"), tensor_f32(llm, "token_embd.weight"));
  EXPECT_FALSE(result.warnings.empty());
}

TEST(Convert, ErrorsNameTheFileAndTheTensor) {
  auto expect_error = [](const std::string& name, test::HfFixture fx,
                         std::function<void(const std::string&)> damage,
                         std::vector<std::string> parts) {
    fx.vocab_json = false;  // keep the test quick; the tokenizer check still runs
    const auto dir = write_fixture("err-" + name, fx);
    if (damage) damage(dir + "/hf");
    const std::string message = error_of(dir);
    for (const auto& part : parts) EXPECT_NE(message.find(part), std::string::npos) << name << ": " << message;
  };
  expect_error("missing-shard", {}, [](const std::string& hf) {
    fs::remove(hf + "/model-00002-of-00002.safetensors");
  }, {"model-00002-of-00002.safetensors", "missing shard", "mm_projector"});
  test::HfFixture shape;
  shape.edit = [](auto& ts) {
    for (auto& t : ts)
      if (t.name == "model.layers.1.mlp.up_proj.weight") t.shape = {8, 16}, t.data.resize(8 * 16 * 2);
  };
  expect_error("shape", shape, {}, {"model-00001-of-00002.safetensors",
                                    "model.layers.1.mlp.up_proj.weight", "[8, 16]", "[16, 8]"});
  test::HfFixture dtype;
  dtype.edit = [](auto& ts) {
    for (auto& t : ts)
      if (t.name == "model.norm.weight") {
        t.dtype = "F32";
        t.data.resize(t.data.size() * 2);
      }
  };
  expect_error("dtype", dtype, {}, {"model-00001-of-00002.safetensors", "model.norm.weight", "F32", "BF16"});
  test::HfFixture unknown;
  unknown.edit = [](auto& ts) { ts.push_back(test::HfFixture{}.make("model.layers.0.mlp.extra_proj.weight", {4})); };
  expect_error("unknown", unknown, {}, {"model-00001-of-00002.safetensors", "model.layers.0.mlp.extra_proj.weight", "unknown"});
  test::HfFixture missing;
  missing.edit = [](auto& ts) {
    ts.erase(std::remove_if(ts.begin(), ts.end(), [](auto& t) { return t.name == "model.layers.1.self_attn.v_proj.bias"; }), ts.end());
  };
  expect_error("missing", missing, {}, {"missing tensor", "model.layers.1.self_attn.v_proj.bias", "blk.1.attn_v.bias"});
  expect_error("truncated", {}, [](const std::string& hf) {
    const auto path = hf + "/model-00001-of-00002.safetensors";
    fs::resize_file(path, fs::file_size(path) - 10);
  }, {"model-00001-of-00002.safetensors", "truncated", "lm_head.weight"});
  expect_error("config", {}, [](const std::string& hf) { fs::remove(hf + "/config.json"); },
               {"config.json", "missing"});
  test::HfFixture tokenizer;
  tokenizer.added_tokens = {{151643, "<|notendoftext|>"}};
  expect_error("tokenizer", tokenizer, {}, {"tokenizer_config.json", "151643", "<|endoftext|>"});
}

TEST(Convert, MapsHuggingFaceNamesToLlamaCppNames) {
  using convert::gguf_name_for;
  EXPECT_EQ(gguf_name_for("model.layers.27.mlp.down_proj.weight", 26), "blk.27.ffn_down.weight");
  EXPECT_EQ(gguf_name_for("model.layers.3.post_attention_layernorm.weight", 26), "blk.3.ffn_norm.weight");
  const std::string t = "model.vision_tower.vision_tower.vision_model.";
  EXPECT_EQ(gguf_name_for(t + "encoder.layers.25.mlp.fc1.bias", 26), "v.blk.25.ffn_up.bias");
  EXPECT_EQ(gguf_name_for(t + "encoder.layers.26.mlp.fc1.bias", 26), "");
  EXPECT_EQ(gguf_name_for(t + "post_layernorm.weight", 26), "");
  EXPECT_EQ(gguf_name_for("model.mm_projector.2.bias", 26), "mm.2.bias");
  EXPECT_EQ(gguf_name_for("lm_head.weight", 26), "output.weight");
}
