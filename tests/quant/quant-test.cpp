#include <edgevln/edgevln.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <random>

#include "driver/streamvln-prompt.h"
#include "gguf.h"
#include "model/backbone-format.h"
#include "model/gguf-file.h"
#include "model/gguf-writer.h"
#include "model/tensor-encode.h"
#include "quant/grids.h"
#include "quant/quantize.h"
#include "test-support.h"

using namespace edgevln;
using namespace edgevln::quant;

namespace {

std::vector<float> random_rows(int64_t nrows, int64_t n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> normal(0.0f, 0.02f);
  std::vector<float> v(static_cast<size_t>(nrows * n));
  for (auto& x : v) x = normal(rng);
  v[3] = 0.2f;  // an outlier, as real weights have
  return v;
}

float f16_ulp(float x) {
  return std::fabs(x) * 0x1.0p-11f + 0x1.0p-24f;
}

std::vector<uint8_t> bytes_of(const model::GgufFile& f, const std::string& name) {
  const auto* t = f.find_tensor(name);
  std::vector<uint8_t> raw(t->bytes);
  f.read_tensor_data(*t, raw.data());
  return raw;
}

bool is_ffn(const std::string& name) {
  return model::tensor_part(name) == "llm.ffn";
}

// A small qwen2 LLM file (2 layers, width 256, FFN 512, a 256-token stand-in vocabulary): the
// quantizer's tests need the layout, not the tokenizer. Matrices F16, norms and biases F32.
const std::string& mini_llm() {
  static const std::string path = [] {
    const std::string p = test::scratch_dir("quant") + "/mini-llm.gguf";
    model::GgufWriter w(p);
    std::vector<std::string> names(256);
    std::vector<const char*> tokens;
    for (size_t i = 0; i < names.size(); ++i) names[i] = "t" + std::to_string(i);
    for (auto& n : names) tokens.push_back(n.c_str());
    std::vector<int32_t> types(256, 1);
    gguf_set_arr_str(w.meta(), "tokenizer.ggml.tokens", tokens.data(), tokens.size());
    gguf_set_arr_data(w.meta(), "tokenizer.ggml.token_type", GGUF_TYPE_INT32, types.data(),
                      types.size());
    model::write_llm_config(w, {2, 256, 512, 4, 2, 256, 4096, 1e-6f, 1e6f});
    w.set_string("edgevln.synth.recipe", "mini");
    std::vector<std::pair<std::string, std::vector<int64_t>>> plan = {
        {"token_embd.weight", {256, 256}}};
    for (uint32_t l = 0; l < 2; ++l) {
      auto n = [&](const char* s) { return model::llm_layer_tensor(l, s); };
      plan.insert(plan.end(), {{n("attn_norm.weight"), {256}},
                               {n("attn_q.weight"), {256, 256}},
                               {n("attn_q.bias"), {256}},
                               {n("attn_k.weight"), {256, 128}},
                               {n("attn_k.bias"), {128}},
                               {n("attn_v.weight"), {256, 128}},
                               {n("attn_v.bias"), {128}},
                               {n("attn_output.weight"), {256, 256}},
                               {n("ffn_norm.weight"), {256}},
                               {n("ffn_gate.weight"), {256, 512}},
                               {n("ffn_up.weight"), {256, 512}},
                               {n("ffn_down.weight"), {512, 256}}});
    }
    plan.push_back({"output_norm.weight", {256}});
    plan.push_back({"output.weight", {256, 256}});
    for (const auto& [name, shape] : plan)
      w.declare_tensor(name, shape.size() == 1 ? GGML_TYPE_F32 : GGML_TYPE_F16, shape);
    w.write_header();
    uint32_t seed = 10;
    for (const auto& [name, shape] : plan) {
      const int64_t rows = shape.size() == 1 ? 1 : shape[1];
      const auto v = random_rows(rows, shape[0], seed++);
      const auto bytes = model::encode_rows(shape.size() == 1 ? GGML_TYPE_F32 : GGML_TYPE_F16,
                                            v.data(), rows, shape[0]);
      w.write_tensor(name, bytes.data(), bytes.size());
    }
    w.finish();
    return p;
  }();
  return path;
}

std::string quantized(const std::string& name, QuantizeOptions o, bool tiny = false) {
  o.in_path = tiny ? test::tiny_backbone().llm_path : mini_llm();
  o.out_path = test::scratch_dir("quant") + "/" + name + ".gguf";
  quantize_file(o);
  return o.out_path;
}

}  // namespace

TEST(Grids, Nf4CodeBookIsQLoRAs) {
  const auto& c = nf4_code_book();
  ASSERT_EQ(c.size(), 16u);
  EXPECT_EQ(c[0], -1.0f);
  EXPECT_EQ(c[7], 0.0f);
  EXPECT_EQ(c[15], 1.0f);
  EXPECT_FLOAT_EQ(c[1], -0.6961928009986877f);
  EXPECT_FLOAT_EQ(c[8], 0.07958029955625534f);
  EXPECT_FLOAT_EQ(c[14], 0.7229568362236023f);
  for (size_t i = 1; i < c.size(); ++i) EXPECT_LT(c[i - 1], c[i]);
}

TEST(Grids, RoundTripErrorIsBoundedByHalfAStep) {
  const int64_t nrows = 6, n = 512;
  const auto x = random_rows(nrows, n, 1);
  for (const char* name : {"int8", "int4", "int2", "nf4"}) {
    const Grid grid = parse_grid(name, "test");
    auto y = x;
    fake_quantize_rows(grid, y.data(), nrows, n);
    const int64_t group = grid.group_size() ? grid.group_size() : n;
    for (int64_t g0 = 0; g0 < nrows * n; g0 += group) {
      float lo = x[g0], hi = x[g0], amax = 0;
      for (int64_t i = g0; i < g0 + group; ++i)
        lo = std::min(lo, x[i]), hi = std::max(hi, x[i]), amax = std::max(amax, std::fabs(x[i]));
      float bound = 0;
      if (grid.kind == GridKind::Int8) bound = amax / 254.0f;
      if (grid.kind == GridKind::Int4) bound = (hi - lo) / 30.0f;
      if (grid.kind == GridKind::Int2) bound = (hi - lo) / 6.0f;
      if (grid.kind == GridKind::Nf4) bound = amax * (1.0f - 0.6961928f) / 2.0f;  // widest gap
      for (int64_t i = g0; i < g0 + group; ++i)
        ASSERT_LE(std::fabs(y[i] - x[i]), bound * 1.001f + f16_ulp(x[i]) + f16_ulp(amax))
            << name << " at " << i;
    }
  }
  // ggml grids: the round trip through ggml, then F16; relative RMS error per type.
  const std::pair<const char*, double> types[] = {
      {"q8_0", 0.01}, {"q4_0", 0.15}, {"iq4_nl", 0.12}, {"q4_k", 0.12}, {"q2_k", 0.6}};
  for (const auto& [name, limit] : types) {
    auto y = x;
    fake_quantize_rows(parse_grid(name, "test"), y.data(), nrows, n);
    double num = 0, den = 0;
    for (size_t i = 0; i < x.size(); ++i) num += (y[i] - x[i]) * (y[i] - x[i]), den += x[i] * x[i];
    EXPECT_LT(std::sqrt(num / den), limit) << name;
    const ggml_type type = model::parse_ggml_type(name, "test");
    const auto direct =
        model::decode_rows(type, model::encode_rows(type, x.data(), nrows, n).data(), nrows, n);
    for (size_t i = 0; i < x.size(); ++i)
      ASSERT_EQ(y[i], ggml_fp16_to_fp32(ggml_fp32_to_fp16(direct[i]))) << name;
  }
}

TEST(Grids, FakeQuantizingTwiceChangesNothing) {
  const int64_t nrows = 8, n = 256;
  for (const char* name : {"int8", "int4", "int2", "nf4", "q8_0", "q4_0"}) {
    auto once = random_rows(nrows, n, 2);
    const Grid grid = parse_grid(name, "test");
    fake_quantize_rows(grid, once.data(), nrows, n);
    auto twice = once;
    fake_quantize_rows(grid, twice.data(), nrows, n);
    EXPECT_EQ(once, twice) << name;
  }
  EXPECT_THROW(parse_grid("int3", "test"), Error);
}

TEST(Quantize, FfnPolicyLeavesEveryOtherTensorByteIdentical) {
  QuantizeOptions o;
  o.type = GGML_TYPE_Q4_0;
  const auto path = quantized("q4_0", o);
  model::GgufFile in(mini_llm()), out(path);
  ASSERT_EQ(in.tensors().size(), out.tensors().size());
  size_t ffn = 0;
  for (const auto& t : in.tensors()) {
    const auto* q = out.find_tensor(t.name);
    ASSERT_NE(q, nullptr) << t.name;
    EXPECT_EQ(q->shape, t.shape);
    if (is_ffn(t.name)) {
      EXPECT_EQ(q->type, GGML_TYPE_Q4_0) << t.name;
      ++ffn;
    } else {
      EXPECT_EQ(q->type, t.type) << t.name;
      EXPECT_EQ(bytes_of(out, t.name), bytes_of(in, t.name)) << t.name;
    }
  }
  EXPECT_EQ(ffn, 6u);
  EXPECT_EQ(out.get_string("edgevln.quant.policy"), "ffn");
  EXPECT_FALSE(out.has_key("edgevln.synth.recipe"));
}

TEST(Quantize, OverrideKvSetsKeysAndRefusesBadText) {
  QuantizeOptions o;
  o.type = GGML_TYPE_Q8_0;
  for (const char* text :
       {"edgevln.driver.constrain_to_actions=bool:true", "edgevln.driver.min_chunk_actions=int:4",
        "edgevln.driver.max_chunk_actions=int:4", "test.negative=int:-3", "test.scale=float:0.5",
        "general.name=str:renamed: a=b", "edgevln.quant.policy=str:mine"})
    o.metadata.push_back(parse_metadata_override(text));
  model::GgufFile out(quantized("override-kv", o));
  const model::TrainedDecoding d = model::read_trained_decoding(out);
  EXPECT_EQ(d.constrain_to_actions, true);
  EXPECT_EQ(d.min_chunk_actions, 4);
  EXPECT_EQ(d.max_chunk_actions, 4);
  EXPECT_EQ(out.get_integer("test.negative"), -3);
  EXPECT_EQ(out.get_f32("test.scale"), 0.5f);
  EXPECT_EQ(out.get_string("general.name"), "renamed: a=b");  // the value may hold = and :
  EXPECT_EQ(out.get_string("edgevln.quant.policy"), "mine");  // set last: it replaces
  EXPECT_EQ(model::GgufFile(mini_llm()).tensors().size(), out.tensors().size());

  for (const auto& [text, message] : std::vector<std::pair<std::string, std::string>>{
           {"key", "expected KEY=TYPE:VALUE"},
           {"=int:1", "expected KEY=TYPE:VALUE"},
           {"key=int", "expected KEY=TYPE:VALUE"},
           {"key=int:4x", "'4x' is not an integer"},
           {"key=int:", "'' is not an integer"},
           {"key=int:99999999999999999999", "is not an integer (int64)"},
           {"key=float:fast", "'fast' is not a number"},
           {"key=bool:yes", "a bool is true or false, got 'yes'"},
           {"key=list:1", "TYPE 'list' is not int, float, bool or str"},
           {"key=int: 4", "' 4' is not an integer"},
           {"key=float:nan", "nan is not a finite float32"},
           {"key=float:inf", "inf is not a finite float32"},
           {"key=float:1e39", "1e39 is not a finite float32"},
           {"general.alignment=int:64", "general.alignment cannot be overridden"},
           {"edgevln.driver.constrain_to_actions=int:1", "constrain_to_actions is a bool"},
           {"edgevln.driver.min_chunk_actions=int:0", "min_chunk_actions is an int in 1..64"},
           {"edgevln.driver.max_chunk_actions=str:4", "max_chunk_actions is an int in 1..64"}}) {
    try {
      parse_metadata_override(text);
      ADD_FAILURE() << text << " was accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("--override-kv '" + text + "'"), std::string::npos)
          << e.what();
      EXPECT_NE(std::string(e.what()).find(message), std::string::npos) << e.what();
    }
  }
}

TEST(Quantize, PoliciesAndOverridesChooseTheTensors) {
  QuantizeOptions o;
  o.type = GGML_TYPE_Q8_0;
  o.policy = Policy::AllLinear;
  EXPECT_EQ(target_of(o, "blk.0.attn_q.weight", 2), "q8_0");
  EXPECT_EQ(target_of(o, "output.weight", 2), "q8_0");
  EXPECT_FALSE(target_of(o, "token_embd.weight", 2));
  EXPECT_FALSE(target_of(o, "blk.0.attn_q.bias", 1));
  o.policy = Policy::Ffn;
  EXPECT_FALSE(target_of(o, "blk.0.attn_q.weight", 2));
  EXPECT_EQ(target_of(o, "blk.3.ffn_down.weight", 2), "q8_0");
  o.overrides = {{"ffn_down", "q4_k"}, {"attn_v", "q8_0"}};
  EXPECT_EQ(target_of(o, "blk.3.ffn_down.weight", 2), "q4_k");
  EXPECT_EQ(target_of(o, "blk.3.attn_v.weight", 2), "q8_0");
  o.policy = Policy::Custom;
  EXPECT_FALSE(target_of(o, "blk.3.ffn_up.weight", 2));
  const auto path = quantized("custom", o);
  model::GgufFile out(path);
  EXPECT_EQ(out.find_tensor("blk.0.ffn_down.weight")->type, GGML_TYPE_Q4_K);
  EXPECT_EQ(out.find_tensor("blk.0.attn_v.weight")->type, GGML_TYPE_Q8_0);
  EXPECT_EQ(out.find_tensor("blk.0.ffn_up.weight")->type, GGML_TYPE_F16);
}

TEST(Quantize, FakeGridKeepsTheLayoutAndIsIdempotent) {
  QuantizeOptions o;
  o.fake = parse_grid("nf4", "test");
  const auto once = quantized("fake-nf4", o);
  QuantizeOptions again = o;
  again.in_path = once;
  again.out_path = test::scratch_dir("quant") + "/fake-nf4-twice.gguf";
  quantize_file(again);
  model::GgufFile in(mini_llm()), a(once), b(again.out_path);
  for (const auto& t : in.tensors()) {
    EXPECT_EQ(a.find_tensor(t.name)->type, is_ffn(t.name) ? GGML_TYPE_F16 : t.type) << t.name;
    EXPECT_EQ(bytes_of(a, t.name), bytes_of(b, t.name)) << t.name;
    if (!is_ffn(t.name)) {
      EXPECT_EQ(bytes_of(a, t.name), bytes_of(in, t.name)) << t.name;
    }
  }
  EXPECT_NE(bytes_of(a, "blk.0.ffn_up.weight"), bytes_of(in, "blk.0.ffn_up.weight"));
  EXPECT_EQ(a.get_string("edgevln.quant.fake_grid"), "nf4");
}

TEST(Quantize, ImportanceMatrixIsRequiredWhereTheTypeNeedsOne) {
  QuantizeOptions o;
  o.type = GGML_TYPE_IQ2_XXS;
  EXPECT_THROW(quantized("iq2-none", o), Error);
  // An imatrix GGUF in llama-imatrix's layout: <name>.in_sum2 and <name>.counts.
  const std::string im_path = test::scratch_dir("quant") + "/imatrix.gguf";
  {
    model::GgufFile in(mini_llm());
    model::GgufWriter w(im_path);
    std::vector<std::pair<std::string, std::vector<float>>> data;
    for (const auto& t : in.tensors())
      if (is_ffn(t.name)) {
        std::vector<float> sums(static_cast<size_t>(t.shape[0]));
        for (size_t i = 0; i < sums.size(); ++i)
          sums[i] = 10.0f * (1.0f + static_cast<float>(i % 7));
        data.push_back({t.name + ".in_sum2", sums});
        data.push_back({t.name + ".counts", {10.0f}});
      }
    for (const auto& [name, v] : data)
      w.declare_tensor(name, GGML_TYPE_F32, {static_cast<int64_t>(v.size()), 1});
    w.write_header();
    for (const auto& [name, v] : data) w.write_tensor(name, v.data(), v.size() * 4);
    w.finish();
  }
  o.imatrix_path = im_path;
  model::GgufFile out(quantized("iq2-imatrix", o));
  EXPECT_EQ(out.find_tensor("blk.1.ffn_gate.weight")->type, GGML_TYPE_IQ2_XXS);
}

TEST(Quantize, QuantizedFileLoadsAndRunsInTheDriver) {
  QuantizeOptions o;
  o.type = GGML_TYPE_IQ4_NL;
  const auto path = quantized("iq4_nl", o, /*tiny=*/true);
  LanguageModel::Options options;
  options.context = 512;
  auto llm = LanguageModel::load(path, options);
  std::vector<float> frame(16 * 256);
  for (size_t i = 0; i < frame.size(); ++i)
    frame[i] = 0.01f * static_cast<float>((i * 37) % 101) - 0.3f;
  llm->append(driver::first_turn("Go to the kitchen.", {}, frame, false));
  const auto gen = llm->generate(3, {151645});
  EXPECT_EQ(gen.tokens.size(), 3u);
  for (float v : llm->logits()) ASSERT_TRUE(std::isfinite(v));
}

TEST(Quantize, DryRunPredictsTheBytesOfEveryPart) {
  QuantizeOptions o;
  o.type = GGML_TYPE_Q4_K;
  o.in_path = mini_llm();
  o.out_path = test::scratch_dir("quant") + "/q4_k.gguf";
  const auto real = quantize_file(o);
  o.dry_run = true;
  o.out_path = test::scratch_dir("quant") + "/never-written.gguf";
  const auto predicted = quantize_file(o);
  EXPECT_FALSE(std::filesystem::exists(o.out_path));
  ASSERT_EQ(predicted.parts.size(), real.parts.size());
  for (const auto& [part, bytes] : real.parts) {
    EXPECT_EQ(predicted.parts.at(part).before, bytes.before) << part;
    EXPECT_EQ(predicted.parts.at(part).after, bytes.after) << part;
  }
  // The header differs by the keys the real run adds (a few dozen bytes).
  EXPECT_NEAR(static_cast<double>(predicted.file_after), static_cast<double>(real.file_after),
              4096);
  EXPECT_EQ(predicted.tensors_changed, real.tensors_changed);
}
