#include <edgevln/edgevln.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>

#include "common/atomic-file.h"
#include "gguf.h"
#include "model/backbone-format.h"
#include "model/gguf-file.h"
#include "model/gguf-writer.h"
#include "model/tensor-encode.h"
#include "model/tokenizer-copy.h"
#include "test-support.h"

namespace edgevln::model {

namespace {

std::string write_sample(const std::string& path) {
  GgufWriter writer(path);
  writer.set_string("general.architecture", "sample");
  writer.set_u32("sample.count", 7);
  writer.declare_tensor("a", GGML_TYPE_F32, {3, 2});
  writer.declare_tensor("b", GGML_TYPE_Q8_0, {64, 2});
  writer.write_header();
  const float a[6] = {1, 2, 3, 4, 5, 6};
  writer.write_tensor("a", a, sizeof(a));
  std::vector<float> b(128);
  for (size_t i = 0; i < b.size(); ++i) b[i] = static_cast<float>(i) / 16.0f;
  const auto encoded = encode_rows(GGML_TYPE_Q8_0, b.data(), 2, 64);
  writer.write_tensor("b", encoded.data(), encoded.size());
  writer.finish();
  return path;
}

void expect_error(const std::function<void()>& call, const std::string& fragment) {
  try {
    call();
    FAIL() << "expected an error containing '" << fragment << "'";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
  }
}

// Copies `src` to `dst` without tensor `drop`, and with tensor `reshape` given `shape` (zeros).
// The metadata is copied, or is only what `keys` writes when given.
void rewrite(const std::string& src, const std::string& dst, const std::string& drop,
             const std::string& reshape = "", const std::vector<int64_t>& shape = {},
             const std::function<void(GgufWriter&)>& keys = {}) {
  GgufFile in(src);
  GgufWriter out(dst);
  if (keys)
    keys(out);
  else
    gguf_set_kv(out.meta(), in.raw());
  for (const auto& t : in.tensors())
    if (t.name != drop) out.declare_tensor(t.name, t.type, t.name == reshape ? shape : t.shape);
  out.write_header();
  for (const auto& t : in.tensors()) {
    if (t.name == drop) continue;
    std::vector<uint8_t> data(t.name == reshape ? out.tensor_bytes(t.name) : t.bytes);
    if (t.name != reshape) in.read_tensor_data(t, data.data());
    out.write_tensor(t.name, data.data(), data.size());
  }
  out.finish();
}

}  // namespace

TEST(Backbone, AbsentTensorsAndWrongShapesNameTheTensor) {
  const auto files = test::tiny_backbone();
  const auto dir = test::scratch_dir("backbone-bad");
  rewrite(files.vision_path, dir + "/no-bias.gguf", "mm.2.bias");
  expect_error([&] { read_vision_config(GgufFile(dir + "/no-bias.gguf")); },
               "missing tensor 'mm.2.bias'");
  rewrite(files.vision_path, dir + "/bad-pos.gguf", "", "v.position_embd.weight", {64, 63});
  expect_error([&] { read_vision_config(GgufFile(dir + "/bad-pos.gguf")); },
               "'v.position_embd.weight' has shape [64, 63], expected [64, 64]");
  rewrite(files.llm_path, dir + "/no-qbias.gguf", "blk.2.attn_q.bias");
  expect_error([&] { read_llm_config(GgufFile(dir + "/no-qbias.gguf")); },
               "missing tensor 'blk.2.attn_q.bias'");
  EXPECT_THROW(VisionEncoder::load(dir + "/bad-pos.gguf"), Error);
  EXPECT_THROW(LanguageModel::load(dir + "/no-qbias.gguf", {}), Error);
}

TEST(Gguf, WriterRoundTripsMetadataAndTensors) {
  const auto path = write_sample(test::scratch_dir("gguf") + "/sample.gguf");
  GgufFile file(path);
  EXPECT_EQ(file.get_string("general.architecture"), "sample");
  EXPECT_EQ(file.get_u32("sample.count"), 7u);
  ASSERT_EQ(file.tensors().size(), 2u);
  const auto& a = file.require_tensor("a", {3, 2}, {GGML_TYPE_F32});
  std::vector<float> data(6);
  file.read_tensor_data(a, data.data());
  EXPECT_EQ(data, (std::vector<float>{1, 2, 3, 4, 5, 6}));
  const auto& b = file.require_tensor("b", {64, 2}, {GGML_TYPE_Q8_0});
  std::vector<uint8_t> raw(b.bytes);
  file.read_tensor_data(b, raw.data());
  const auto decoded = decode_rows(GGML_TYPE_Q8_0, raw.data(), 2, 64);
  EXPECT_NEAR(decoded[127], 127.0f / 16.0f, 0.05f);
}

TEST(Gguf, WriterRejectsMisuseAndLeavesNoFile) {
  const auto dir = test::scratch_dir("gguf-misuse");
  const auto path = dir + "/never.gguf";
  std::filesystem::remove(path);
  {
    GgufWriter writer(path);
    writer.declare_tensor("x", GGML_TYPE_F32, {4});
    writer.declare_tensor("y", GGML_TYPE_F32, {4});
    const float v[4] = {};
    expect_error([&] { writer.write_tensor("y", v, sizeof(v)); }, "out of declaration order");
    expect_error([&] { writer.write_tensor("x", v, 8); }, "expected 16");
  }
  {
    GgufWriter writer(path);
    expect_error([&] { writer.declare_tensor("z", GGML_TYPE_Q4_0, {33}); }, "block size");
  }
  EXPECT_FALSE(std::filesystem::exists(path)) << "an unfinished writer must leave nothing behind";
  EXPECT_TRUE(std::filesystem::is_empty(dir));
}

TEST(Gguf, FailedRewriteKeepsTheExistingFile) {
  const auto path = write_sample(test::scratch_dir("gguf-keep") + "/kept.gguf");
  const auto before = read_file(path);
  {
    GgufWriter writer(path);
    writer.declare_tensor("x", GGML_TYPE_F32, {4});
    expect_error([&] { writer.finish(); }, "only 0 of 1 tensors");
  }
  EXPECT_EQ(read_file(path), before);
}

TEST(Gguf, BadFilesGiveClearErrors) {
  const auto dir = test::scratch_dir("gguf-bad");
  expect_error([&] { GgufFile f(dir + "/missing.gguf"); }, "missing or unreadable");
  write_file_atomic(dir + "/empty.gguf", "");
  expect_error([&] { GgufFile f(dir + "/empty.gguf"); }, "not a GGUF file");
  write_file_atomic(dir + "/text.gguf", "hello, this is not a model");
  expect_error([&] { GgufFile f(dir + "/text.gguf"); }, "not a GGUF file");

  const auto whole = read_file(write_sample(dir + "/whole.gguf"));
  write_file_atomic(dir + "/cut-data.gguf", whole.substr(0, whole.size() - 40));
  expect_error([&] { GgufFile f(dir + "/cut-data.gguf"); }, "truncated: tensor 'b'");
  write_file_atomic(dir + "/cut-header.gguf", whole.substr(0, 60));
  expect_error([&] { GgufFile f(dir + "/cut-header.gguf"); }, "corrupt or truncated GGUF header");
}

TEST(Gguf, KeyAndTensorErrorsNameTheField) {
  const auto path = write_sample(test::scratch_dir("gguf-fields") + "/sample.gguf");
  GgufFile file(path);
  expect_error([&] { file.get_u32("general.architecture"); }, "'general.architecture' has type");
  expect_error([&] { file.get_string("nope"); }, "missing key 'nope'");
  expect_error([&] { file.require_tensor("c", {1}); }, "missing tensor 'c'");
  expect_error([&] { file.require_tensor("a", {2, 3}); }, "has shape [3, 2], expected [2, 3]");
  expect_error([&] { file.require_tensor("a", {3, 2}, {GGML_TYPE_F16}); }, "expected f16");
  // A weight stored as integers would abort in ggml's matmul: refused by name.
  const std::string ints = test::scratch_dir("gguf-fields") + "/ints.gguf";
  {
    GgufWriter writer(ints);
    writer.declare_tensor("w", GGML_TYPE_I32, {3, 2});
    writer.write_header();
    const int32_t w[6] = {1, 2, 3, 4, 5, 6};
    writer.write_tensor("w", w, sizeof(w));
    writer.finish();
  }
  expect_error(
      [&] {
        GgufFile(ints).require_tensor("w", {3, 2});
      },
      ints + ": tensor 'w' has type i32, expected a float or quantized type (a weight)");
}

TEST(Backbone, TrainedDecodingKeysAreReadAndValidated) {
  const auto dir = test::scratch_dir("gguf-decoding");
  const auto file_with = [&](const std::string& name,
                             const std::function<void(GgufWriter&)>& keys) {
    const std::string path = dir + "/" + name + ".gguf";
    GgufWriter w(path);
    keys(w);
    w.write_header();
    w.finish();
    return path;
  };
  const TrainedDecoding none =
      read_trained_decoding(GgufFile(file_with("none", [](GgufWriter&) {})));
  EXPECT_FALSE(none.constrain_to_actions || none.min_chunk_actions || none.max_chunk_actions);
  const std::string four_path =
      file_with("four", [](GgufWriter& w) { write_trained_decoding(w, true, 4, 4); });
  const TrainedDecoding four = read_trained_decoding(GgufFile(four_path));
  EXPECT_EQ(four.constrain_to_actions, true);
  EXPECT_EQ(four.min_chunk_actions, 4);
  EXPECT_EQ(four.max_chunk_actions, 4);
  // llama-quantize-style overrides store integers as int64: read the same.
  const std::string wide = file_with(
      "wide", [](GgufWriter& w) { gguf_set_val_i64(w.meta(), keys::kDriverMaxChunk, 6); });
  EXPECT_EQ(read_trained_decoding(GgufFile(wide)).max_chunk_actions, 6);
  const std::string text =
      file_with("text", [](GgufWriter& w) { w.set_string(keys::kDriverConstrain, "yes"); });
  expect_error([&] { read_trained_decoding(GgufFile(text)); },
               text + ": key 'edgevln.driver.constrain_to_actions' has type str, expected a bool");
  const std::string zero =
      file_with("zero", [](GgufWriter& w) { w.set_u32(keys::kDriverMinChunk, 0); });
  expect_error([&] { read_trained_decoding(GgufFile(zero)); },
               "'edgevln.driver.min_chunk_actions' is 0, expected 1..64 actions");
  const std::string crossed =
      file_with("crossed", [](GgufWriter& w) { write_trained_decoding(w, true, 5, 4); });
  expect_error(
      [&] { read_trained_decoding(GgufFile(crossed)); },
      "'edgevln.driver.min_chunk_actions' (5) exceeds 'edgevln.driver.max_chunk_actions' (4)");
  const std::string negative = file_with("negative", [](GgufWriter& w) {
    gguf_set_val_i32(w.meta(), keys::kDriverMinChunk, -2);
    gguf_set_val_u64(w.meta(), "test.huge", UINT64_MAX);
  });
  expect_error([&] { read_trained_decoding(GgufFile(negative)); }, "is -2, expected 1..64 actions");
  EXPECT_EQ(GgufFile(negative).get_integer(keys::kDriverMinChunk), -2);
  expect_error([&] { GgufFile(negative).get_integer("test.huge"); }, "'test.huge' is too large");
  const std::string floating =
      file_with("float", [](GgufWriter& w) { w.set_f32(keys::kDriverMaxChunk, 4); });
  expect_error([&] { read_trained_decoding(GgufFile(floating)); }, "expected an integer");

  // The public form: the file's keys over the given options, the rest kept.
  DriverOptions base;
  base.window_steps = 16;
  base.max_chunk_actions = 5;
  const DriverOptions trained = trained_driver_options(four_path, base);
  EXPECT_TRUE(trained.constrain_to_actions);
  EXPECT_EQ(trained.min_chunk_actions, 4);
  EXPECT_EQ(trained.max_chunk_actions, 4);
  EXPECT_EQ(trained.window_steps, 16);
  const DriverOptions untouched =
      trained_driver_options(file_with("plain", [](GgufWriter&) {}), base);
  EXPECT_FALSE(untouched.constrain_to_actions);
  EXPECT_EQ(untouched.max_chunk_actions, 5);
  expect_error([&] { trained_driver_options(crossed); }, crossed + ": ");
}

TEST(Backbone, NonFiniteOrNegativeHyperparametersAreRefusedAtLoad) {
  // Each would pass into a ggml graph and die there (GGML_ASSERT(eps >= 0.0f)) or turn every
  // output into NaN; the readers refuse them first, naming the key.
  const auto files = test::tiny_backbone();
  const LlmConfig llm = read_llm_config(GgufFile(files.llm_path));
  const VisionConfig vision = read_vision_config(GgufFile(files.vision_path));
  const auto dir = test::scratch_dir("gguf-hyperparameters");
  // A header-only file of `config` with `edit` applied, written by `write` (the readers check
  // the keys before any tensor).
  const auto edited = [&](const std::string& name, auto config, const auto& edit, auto write) {
    edit(config);
    GgufWriter w(dir + "/" + name + ".gguf");
    write(w, config);
    w.write_header();
    w.finish();
    return GgufFile(dir + "/" + name + ".gguf");
  };
  const auto llm_with = [&](const std::string& name, const auto& edit) {
    return edited(name, llm, edit, write_llm_config);
  };
  const auto vision_with = [&](const std::string& name, const auto& edit) {
    return edited(name, vision, edit, write_vision_config);
  };
  const float nan = std::nanf(""), inf = INFINITY;
  expect_error(
      [&] { read_llm_config(llm_with("eps-nan", [&](LlmConfig& c) { c.rms_eps = nan; })); },
      "'qwen2.attention.layer_norm_rms_epsilon' is nan, expected a finite value >= 0");
  expect_error(
      [&] { read_llm_config(llm_with("eps-neg", [](LlmConfig& c) { c.rms_eps = -1e-6f; })); },
      "'qwen2.attention.layer_norm_rms_epsilon' is -1e-06, expected a finite value >= 0");
  expect_error(
      [&] { read_llm_config(llm_with("rope-inf", [&](LlmConfig& c) { c.rope_theta = inf; })); },
      "'qwen2.rope.freq_base' is inf, expected a finite value > 0");
  expect_error([&] { read_llm_config(llm_with("rope-0", [](LlmConfig& c) { c.rope_theta = 0; })); },
               "'qwen2.rope.freq_base' is 0, expected a finite value > 0");
  expect_error(
      [&] {
        read_vision_config(vision_with("ln-nan", [&](VisionConfig& c) { c.layer_norm_eps = nan; }));
      },
      "'clip.vision.attention.layer_norm_epsilon' is nan");
  expect_error(
      [&] {
        read_vision_config(
            vision_with("mean-inf", [&](VisionConfig& c) { c.image_mean[1] = inf; }));
      },
      "'clip.vision.image_mean' is inf, expected a finite value");
  expect_error(
      [&] {
        read_vision_config(vision_with("std-inf", [&](VisionConfig& c) { c.image_std[2] = inf; }));
      },
      "'clip.vision.image_std' is inf, expected a finite value > 0");
  expect_error(
      [&] {
        read_vision_config(vision_with("std-0", [](VisionConfig& c) { c.image_std[0] = 0; }));
      },
      "'clip.vision.image_std' is 0, expected a finite value > 0");
}

TEST(Backbone, SynthNeedsATokenizerFileForTheLlm) {
  SynthOptions o;
  o.preset = "tiny";
  o.out_dir = test::scratch_dir("synth-no-vocab");
  expect_error([&] { synthesize_backbone(o); }, "synth: no Qwen2 tokenizer GGUF given");
  o.write_llm = false;  // the vision file alone needs none
  EXPECT_NO_THROW(synthesize_backbone(o));
}

TEST(Backbone, SynthTinyValidatesAndSwappedRolesAreRejected) {
  const auto files = test::tiny_backbone();
  GgufFile llm(files.llm_path), vision(files.vision_path);
  const auto lc = read_llm_config(llm);
  EXPECT_EQ(lc.n_embd, 256u);
  EXPECT_EQ(lc.n_vocab, 152064u);  // the tokenizer padded to the checkpoint's vocabulary
  const auto vc = read_vision_config(vision);
  EXPECT_EQ(vc.tokens_per_frame(), 16u);
  EXPECT_EQ(vc.feature_layer, 2u);  // the last stored layer is dropped, as StreamVLN does
  EXPECT_EQ(vc.projection_dim, lc.n_embd);
  expect_error([&] { read_llm_config(vision); }, "expected 'qwen2'");
  expect_error([&] { read_vision_config(llm); }, "expected 'clip'");
}

// A larger image runs a larger patch grid, pooled as StreamVLN pools it, through the encoder.
TEST(Backbone, SynthImageSizeOverrideGivesTheLargerGrid) {
  SynthOptions o;
  o.vocab_path = test::qwen2_vocab();
  o.preset = "micro";
  o.write_llm = false;
  o.vision_image_size = 70;  // 5x5 patches of 14, pooled to 3x3
  o.out_dir = test::scratch_dir("synth-image-70");
  const auto files = synthesize_backbone(o);
  const auto vc = read_vision_config(GgufFile(files.vision_path));
  EXPECT_EQ(vc.patch_grid(), 5u);
  EXPECT_EQ(vc.tokens_per_frame(), 9u);
  auto encoder = VisionEncoder::load(files.vision_path);
  Image image;
  image.width = 40;
  image.height = 30;
  image.rgb.assign(40 * 30 * 3, 90);
  EXPECT_EQ(encoder->encode(image).size(), 9u * vc.projection_dim);
  o.vision_init = SynthOptions::VisionInit::Located;
  expect_error([&] { synthesize_backbone(o); }, "random tower only");
  o.vision_init = SynthOptions::VisionInit::Random;
  o.vision_image_size = 10;
  expect_error([&] { synthesize_backbone(o); }, "smaller than one patch");
}

// Every field away from the tiny preset's value (within what its tensors allow), written by
// write_*_config onto the tiny tensors, must read back unchanged.
TEST(Backbone, WrittenConfigReadsBackTheSame) {
  const auto files = test::tiny_backbone();
  const auto dir = test::scratch_dir("backbone-config");
  LlmConfig lc = read_llm_config(GgufFile(files.llm_path));
  lc.n_ctx_train = 777;
  lc.rms_eps = 1e-5f;
  lc.rope_theta = 5e5f;
  rewrite(files.llm_path, dir + "/llm.gguf", "", "", {}, [&](GgufWriter& w) {
    copy_qwen2_tokenizer(w, test::qwen2_vocab(), lc.n_vocab);
    write_llm_config(w, lc);
  });
  const LlmConfig lr = read_llm_config(GgufFile(dir + "/llm.gguf"));
  EXPECT_EQ(lr.n_layer, lc.n_layer);
  EXPECT_EQ(lr.n_embd, lc.n_embd);
  EXPECT_EQ(lr.n_ff, lc.n_ff);
  EXPECT_EQ(lr.n_head, lc.n_head);
  EXPECT_EQ(lr.n_head_kv, lc.n_head_kv);
  EXPECT_EQ(lr.n_vocab, lc.n_vocab);
  EXPECT_EQ(lr.n_ctx_train, lc.n_ctx_train);
  EXPECT_EQ(lr.rms_eps, lc.rms_eps);
  EXPECT_EQ(lr.rope_theta, lc.rope_theta);

  VisionConfig vc = read_vision_config(GgufFile(files.vision_path));
  vc.feature_layer = 1;
  vc.layer_norm_eps = 1e-5f;
  vc.image_mean = {0.4f, 0.5f, 0.6f};
  vc.image_std = {0.2f, 0.3f, 0.25f};
  vc.pooled_grid = 3;
  vc.tower_gelu = "erf";
  vc.projector_gelu = "tanh";
  rewrite(files.vision_path, dir + "/vision.gguf", "", "", {},
          [&](GgufWriter& w) { write_vision_config(w, vc); });
  const GgufFile vision(dir + "/vision.gguf");
  const VisionConfig vr = read_vision_config(vision);
  EXPECT_EQ(vr.image_size, vc.image_size);
  EXPECT_EQ(vr.patch_size, vc.patch_size);
  EXPECT_EQ(vr.width, vc.width);
  EXPECT_EQ(vr.n_ff, vc.n_ff);
  EXPECT_EQ(vr.n_head, vc.n_head);
  EXPECT_EQ(vr.n_layer_stored, vc.n_layer_stored);
  EXPECT_EQ(vr.feature_layer, vc.feature_layer);
  EXPECT_EQ(vr.layer_norm_eps, vc.layer_norm_eps);
  EXPECT_EQ(vr.image_mean, vc.image_mean);
  EXPECT_EQ(vr.image_std, vc.image_std);
  EXPECT_EQ(vr.projector_hidden, vc.projector_hidden);
  EXPECT_EQ(vr.projection_dim, vc.projection_dim);
  EXPECT_EQ(vr.pooled_grid, vc.pooled_grid);
  EXPECT_EQ(vr.tower_gelu, vc.tower_gelu);
  EXPECT_EQ(vr.projector_gelu, vc.projector_gelu);
  EXPECT_EQ(vr.pooling_mode, vc.pooling_mode);
  EXPECT_EQ(vr.resize, vc.resize);
  // mtmd's keys: run feature_layer blocks of the block_count stored, with ggml_gelu.
  const int64_t layers = gguf_find_key(vision.raw(), "clip.vision.feature_layer");
  ASSERT_GE(layers, 0);
  ASSERT_EQ(gguf_get_arr_n(vision.raw(), layers), 1u);
  EXPECT_EQ(static_cast<const int32_t*>(gguf_get_arr_data(vision.raw(), layers))[0], 1);
  EXPECT_TRUE(gguf_get_val_bool(vision.raw(), gguf_find_key(vision.raw(), "clip.use_gelu")));
}

TEST(Backbone, EncodeRejectsRowsThatDoNotFitTheType) {
  std::vector<float> rows(100, 1.0f);
  expect_error([&] { encode_rows(GGML_TYPE_Q4_K, rows.data(), 1, 100); }, "multiple of 256");
  expect_error([&] { parse_ggml_type("q9_9", "--ffn-type"); }, "--ffn-type: unknown");
  EXPECT_EQ(parse_ggml_type("IQ4_NL", "t"), GGML_TYPE_IQ4_NL);
}

TEST(Backbone, SynthInitSpreadsAreTheRequestedOnes) {
  auto spread = [](float llm_std, float position_std, bool vision) {
    SynthOptions o;
    o.vocab_path = test::qwen2_vocab();
    o.vocab_path = test::qwen2_vocab();
    o.preset = "micro";
    o.seed = 5;
    o.weight_type = o.ffn_type = GGML_TYPE_F32;
    o.write_llm = !vision;
    o.write_vision = vision;
    o.llm_init_std = llm_std;
    o.vision_position_std = position_std;
    o.out_dir = test::scratch_dir("synth-std-" + std::to_string(llm_std) + "-" +
                                  std::to_string(position_std));
    const SynthResult files = synthesize_backbone(o);
    GgufFile file(vision ? files.vision_path : files.llm_path);
    const TensorInfo* t =
        file.find_tensor(vision ? "v.position_embd.weight" : "blk.0.ffn_up.weight");
    std::vector<float> w(t->bytes / sizeof(float));
    file.read_tensor_data(*t, w.data());
    double sum = 0, squares = 0;
    for (float x : w) sum += x, squares += double(x) * x;
    const auto n = static_cast<double>(w.size());
    const double mean = sum / n;
    return std::sqrt(squares / n - mean * mean);
  };
  EXPECT_NEAR(spread(0.02f, 0.5f, false), 0.02, 0.0005);
  EXPECT_NEAR(spread(0.125f, 0.5f, false), 0.125, 0.003);
  EXPECT_NEAR(spread(0.02f, 0.5f, true), 0.5, 0.05);
  EXPECT_NEAR(spread(0.02f, 0.05f, true), 0.05, 0.005);
}

}  // namespace edgevln::model
