// Writes the seed inputs of tests/fuzz/corpus/<target>/ with the project's own writers (tiny
// GGUF backbones, stop heads and checkpoints, safetensors, episode and collection files,
// request bodies) and slices of data/ (the bench episode's frames and poses), plus malformed
// variants of each. Deterministic: the same files every run. The regression-* inputs are not
// its: they are crashes found by fuzzing, kept as found.
//   fuzz-make-seeds tests/fuzz/corpus data
#include <edgevln/edgevln.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <string>
#include <vector>

#include "convert/safetensors.h"
#include "eval/episode-io.h"
#include "fuzz-support.h"
#include "gguf.h"
#include "model/backbone-format.h"
#include "model/gguf-writer.h"
#include "stb_image_write.h"
#include "stop/collection-file.h"
#include "stop/head-file.h"
#include "train/adamw.h"
#include "train/checkpoint.h"
#include "vision/image-io.h"

using namespace edgevln;
using nlohmann::json;
namespace fs = std::filesystem;

namespace {

std::string g_out;

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path + ": cannot read");
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

void seed(const std::string& target, const std::string& name, const std::string& bytes) {
  const fs::path dir = fs::path(g_out) / target;
  fs::create_directories(dir);
  fuzz::write_file((dir / name).string(), bytes);
}

std::string scratch(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / "edgevln-fuzz-seeds";
  fs::create_directories(dir);
  return (dir / name).string();
}

// Deterministic small values: weights need no meaning here, only a valid file.
std::vector<float> ramp(size_t n, float scale = 0.01f) {
  std::vector<float> v(n);
  for (size_t i = 0; i < n; ++i) v[i] = scale * static_cast<float>(static_cast<int>(i % 17) - 8);
  return v;
}

int64_t elements(const std::vector<int64_t>& shape) {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  return n;
}

struct Tensor {
  std::string name;
  std::vector<int64_t> shape;
};

void write_tensors(model::GgufWriter& w, const std::vector<Tensor>& tensors) {
  for (const auto& t : tensors) w.declare_tensor(t.name, GGML_TYPE_F32, t.shape);
  w.write_header();
  for (const auto& t : tensors) {
    const auto values = ramp(static_cast<size_t>(elements(t.shape)));
    w.write_tensor(t.name, values.data(), values.size() * sizeof(float));
  }
  w.finish();
}

// ---- GGUF backbone files ---------------------------------------------------------------------

std::string tiny_llm() {
  model::LlmConfig c;
  c.n_layer = 1, c.n_embd = 8, c.n_ff = 16, c.n_head = 2, c.n_head_kv = 1, c.n_ctx_train = 64;
  c.rms_eps = 1e-6f, c.rope_theta = 1e6f;
  const int64_t e = 8, f = 16, v = 6, kv = 4;
  const std::string path = scratch("llm.gguf");
  model::GgufWriter w(path);
  model::write_llm_config(w, c);
  model::write_trained_decoding(w, true, 1, 4);
  const char* tokens[] = {"<|endoftext|>", "a", "b", "c", "d", "e"};
  gguf_set_arr_str(w.meta(), "tokenizer.ggml.tokens", tokens, 6);
  std::vector<Tensor> t = {
      {"token_embd.weight", {e, v}}, {"output_norm.weight", {e}}, {"output.weight", {e, v}}};
  for (const char* s : {"attn_norm.weight"}) t.push_back({model::llm_layer_tensor(0, s), {e}});
  t.push_back({model::llm_layer_tensor(0, "attn_q.weight"), {e, e}});
  t.push_back({model::llm_layer_tensor(0, "attn_q.bias"), {e}});
  t.push_back({model::llm_layer_tensor(0, "attn_k.weight"), {e, kv}});
  t.push_back({model::llm_layer_tensor(0, "attn_k.bias"), {kv}});
  t.push_back({model::llm_layer_tensor(0, "attn_v.weight"), {e, kv}});
  t.push_back({model::llm_layer_tensor(0, "attn_v.bias"), {kv}});
  t.push_back({model::llm_layer_tensor(0, "attn_output.weight"), {e, e}});
  t.push_back({model::llm_layer_tensor(0, "ffn_norm.weight"), {e}});
  t.push_back({model::llm_layer_tensor(0, "ffn_gate.weight"), {e, f}});
  t.push_back({model::llm_layer_tensor(0, "ffn_up.weight"), {e, f}});
  t.push_back({model::llm_layer_tensor(0, "ffn_down.weight"), {f, e}});
  write_tensors(w, t);
  return slurp(path);
}

std::string tiny_vision() {
  model::VisionConfig c;
  c.image_size = 14, c.patch_size = 7, c.width = 8, c.n_ff = 16, c.n_head = 2;
  c.n_layer_stored = 1, c.feature_layer = 1, c.layer_norm_eps = 1e-6f;
  c.projection_dim = 8, c.pooled_grid = 1;
  const int64_t w8 = 8, f = 16, p = 7, h = 16, d = 8;
  const std::string path = scratch("vision.gguf");
  model::GgufWriter w(path);
  model::write_vision_config(w, c);
  std::vector<Tensor> t = {{"v.patch_embd.weight", {p, p, 3, w8}},
                           {"v.patch_embd.bias", {w8}},
                           {"v.position_embd.weight", {w8, 4}}};
  for (const char* name : {"attn_q", "attn_k", "attn_v", "attn_out"}) {
    t.push_back({model::vision_layer_tensor(0, (std::string(name) + ".weight").c_str()), {w8, w8}});
    t.push_back({model::vision_layer_tensor(0, (std::string(name) + ".bias").c_str()), {w8}});
  }
  for (const char* name : {"ln1", "ln2"}) {
    t.push_back({model::vision_layer_tensor(0, (std::string(name) + ".weight").c_str()), {w8}});
    t.push_back({model::vision_layer_tensor(0, (std::string(name) + ".bias").c_str()), {w8}});
  }
  t.push_back({model::vision_layer_tensor(0, "ffn_up.weight"), {w8, f}});
  t.push_back({model::vision_layer_tensor(0, "ffn_up.bias"), {f}});
  t.push_back({model::vision_layer_tensor(0, "ffn_down.weight"), {f, w8}});
  t.push_back({model::vision_layer_tensor(0, "ffn_down.bias"), {w8}});
  t.push_back({"mm.0.weight", {w8, h}});
  t.push_back({"mm.0.bias", {h}});
  t.push_back({"mm.2.weight", {h, d}});
  t.push_back({"mm.2.bias", {d}});
  write_tensors(w, t);
  return slurp(path);
}

// Header only: the key/value and tensor tables of `file`, no tensor data.
std::string header_of(const std::string& file) {
  const std::string path = scratch("header.gguf");
  fuzz::write_file(path, file);
  gguf_init_params params = {/*no_alloc=*/true, /*ctx=*/nullptr};
  gguf_context* ctx = gguf_init_from_file(path.c_str(), params);
  if (!ctx) throw Error("header_of: not a GGUF");
  const size_t offset = gguf_get_data_offset(ctx);
  gguf_free(ctx);
  return file.substr(0, offset);
}

void gguf_seeds(const std::string& data_dir) {
  const std::string llm = tiny_llm(), vision = tiny_vision();
  seed("gguf", "llm-tiny.gguf", llm);
  seed("gguf", "vision-tiny.gguf", vision);
  seed("gguf", "llm-header-only.gguf", header_of(llm));
  seed("gguf", "vision-truncated.gguf", vision.substr(0, vision.size() / 2));
  std::string version = llm;
  version[4] = 99;  // the GGUF version field
  seed("gguf", "llm-bad-version.gguf", version);
  seed("gguf", "not-gguf.txt", "GGML this is not a model\n");
  // The shipped vision file's first 4 KiB: a real header cut inside its tensor table.
  seed("gguf", "reference-vision-first-4k.gguf",
       slurp(data_dir + "/reference-model/vision.gguf").substr(0, 4096));
}

// ---- stop heads and checkpoints --------------------------------------------------------------

std::string head_file(stop::HeadKind kind) {
  stop::HeadConfig c = stop::default_head_config(kind, 8, 6, 1);
  c.mlp_widths = {4};
  c.latte = {8, 1, 2, 16, 4, 2};
  c.backbone_llm = "llm.gguf";
  c.training = R"({"epochs": 1})";
  stop::HeadFile head;
  head.config = c;
  head.weights = stop::initial_weights(c, 7);
  const std::string path = scratch(std::string("head-") + stop::kind_name(kind) + ".gguf");
  stop::write_head_file(path, head);
  return slurp(path);
}

void stop_head_seeds() {
  for (auto kind : {stop::HeadKind::Latte, stop::HeadKind::MlpFilm, stop::HeadKind::MlpHidden,
                    stop::HeadKind::MlpVision})
    seed("stop-head", std::string(stop::kind_name(kind)) + ".gguf", head_file(kind));
  const std::string latte = head_file(stop::HeadKind::Latte);
  seed("stop-head", "latte-truncated.gguf", latte.substr(0, latte.size() * 3 / 4));
  seed("stop-head", "latte-header-only.gguf", header_of(latte));
}

// The parameters fuzz-checkpoint.cpp loads into: the same names and shapes.
struct Parameters {
  ggml_context* ctx = nullptr;
  std::unique_ptr<train::AdamW> optimizer;
  Parameters() {
    ggml_init_params params = {/*mem_size=*/1 << 16, /*mem_buffer=*/nullptr, /*no_alloc=*/false};
    ctx = ggml_init(params);
    ggml_tensor* weight = ggml_new_tensor_2d(ctx, GGML_TYPE_F32, 3, 2);
    ggml_set_name(weight, "w.weight");
    ggml_tensor* bias = ggml_new_tensor_1d(ctx, GGML_TYPE_F32, 3);
    ggml_set_name(bias, "b.bias");
    const auto w = ramp(6), b = ramp(3);
    std::copy(w.begin(), w.end(), static_cast<float*>(weight->data));
    std::copy(b.begin(), b.end(), static_cast<float*>(bias->data));
    optimizer = std::make_unique<train::AdamW>(std::vector<ggml_tensor*>{weight, bias},
                                               train::AdamWOptions{});
  }
  ~Parameters() {
    optimizer.reset();
    ggml_free(ctx);
  }
};

void checkpoint_seeds() {
  Parameters p;
  train::TrainingCounters c;
  c.seed = 3, c.step = 12, c.epoch = 1, c.epoch_position = 4, c.epoch_size = 10;
  c.epoch_loss_sum = 2.5, c.epoch_labels = 40, c.epoch_correct = 21;
  const std::string path = scratch("checkpoint.gguf");
  train::save_checkpoint(path, *p.optimizer, c, train::kBackboneCheckpoint, {{"best_val", 0.5}});
  const std::string good = slurp(path);
  seed("checkpoint", "checkpoint.gguf", good);
  train::save_checkpoint(path, *p.optimizer, c, train::kBackboneCheckpoint);
  seed("checkpoint", "checkpoint-no-extras.gguf", slurp(path));
  train::save_checkpoint(path, *p.optimizer, c, "vision-trainer-v1", {{"best_val", 0.5}});
  seed("checkpoint", "checkpoint-other-kind.gguf", slurp(path));
  seed("checkpoint", "checkpoint-truncated.gguf", good.substr(0, good.size() - 40));
}

// ---- safetensors and the Hugging Face folder -------------------------------------------------

std::string safetensors(const json& header, const std::string& data) {
  const std::string text = header.dump();
  std::string out(8, '\0');
  for (size_t k = 0; k < 8; ++k) out[k] = static_cast<char>((text.size() >> (8 * k)) & 0xFF);
  return out + text + data;
}

void safetensors_seeds() {
  const json header = {
      {"__metadata__", {{"format", "pt"}}},
      {"a.f32", {{"dtype", "F32"}, {"shape", {2, 3}}, {"data_offsets", {0, 24}}}},
      {"b.f16", {{"dtype", "F16"}, {"shape", {4}}, {"data_offsets", {24, 32}}}},
      {"c.bf16", {{"dtype", "BF16"}, {"shape", {2, 2}}, {"data_offsets", {32, 40}}}},
      {"d.i64", {{"dtype", "I64"}, {"shape", {1}}, {"data_offsets", {40, 48}}}},
      {"e.empty", {{"dtype", "F32"}, {"shape", {0, 5}}, {"data_offsets", {48, 48}}}}};
  std::string data;
  for (int k = 0; k < 48; ++k) data.push_back(static_cast<char>(k * 7 + 0x3c));
  const std::string good = safetensors(header, data);
  seed("safetensors", "tiny.safetensors", good);
  seed("safetensors", "truncated.safetensors", good.substr(0, good.size() - 10));
  json overlapping = header;
  overlapping["a.f32"]["data_offsets"] = {0, 28};
  seed("safetensors", "wrong-size.safetensors", safetensors(overlapping, data));
  std::string huge = good;
  huge[7] = '\x7f';  // header length far beyond the file
  seed("safetensors", "header-length-too-large.safetensors", huge);
  seed("safetensors", "header-not-json.safetensors",
       safetensors(json("x"), "").replace(8, 3, "{[,"));
}

void hf_config_seeds() {
  const json config = {{"architectures", {"StreamVLNForCausalLM"}},
                       {"hidden_size", 8},
                       {"intermediate_size", 16},
                       {"num_hidden_layers", 1},
                       {"num_attention_heads", 2},
                       {"num_key_value_heads", 1},
                       {"vocab_size", 6},
                       {"max_position_embeddings", 64},
                       {"rms_norm_eps", 1e-6},
                       {"rope_theta", 1000000.0},
                       {"tie_word_embeddings", false},
                       {"torch_dtype", "bfloat16"},
                       {"hidden_act", "silu"},
                       {"rope_scaling", nullptr},
                       {"mm_projector_type", "mlp2x_gelu"},
                       {"mm_spatial_pool_mode", "bilinear"},
                       {"mm_hidden_size", 8},
                       {"vision_config",
                        {{"hidden_size", 8},
                         {"intermediate_size", 16},
                         {"num_attention_heads", 2},
                         {"num_hidden_layers", 3},
                         {"image_size", 28},
                         {"patch_size", 14},
                         {"layer_norm_eps", 1e-6},
                         {"hidden_act", "gelu_pytorch_tanh"}}}};
  seed("hf-config", "config.json", "0" + config.dump(2));
  json builtin = config;
  builtin.erase("vision_config");
  builtin["mm_hidden_size"] = 1152;
  builtin["mm_vision_tower"] = "google/siglip-so400m-patch14-384";
  seed("hf-config", "config-builtin-tower.json", "0" + builtin.dump());
  json wrong = config;
  wrong["num_key_value_heads"] = 3;
  wrong["torch_dtype"] = "int8";
  seed("hf-config", "config-bad-heads.json", "0" + wrong.dump());
  seed("hf-config", "config-truncated.json", "0" + config.dump().substr(0, 100));
  seed("hf-config", "generation-config.json",
       "1" + json{{"do_sample", false},
                  {"eos_token_id", {5, 0}},
                  {"repetition_penalty", 1.05},
                  {"temperature", 0.7},
                  {"top_k", 20},
                  {"top_p", 0.8}}
                 .dump());
  seed("hf-config", "vocab.json", "2" + json{{"a", 1}, {"b", 2}, {"\u0120c", 3}}.dump());
  seed("hf-config", "tokenizer.json",
       "3" + json{{"model", {{"type", "BPE"}, {"vocab", {{"a", 0}, {"b", 1}}}}},
                  {"added_tokens", {{{"id", 2}, {"content", "<|im_start|>"}, {"special", true}}}}}
                 .dump());
  seed("hf-config", "tokenizer-config.json",
       "4" + json{{"added_tokens_decoder",
                   {{"4", {{"content", "<|im_end|>"}, {"special", true}}},
                    {"5", {{"content", "<image>"}, {"special", false}}}}}}
                 .dump());
  seed("hf-config", "index.json",
       "5" + json{{"metadata", {{"total_size", 8}}},
                  {"weight_map", {{"w", "model-00001-of-00001.safetensors"}}}}
                 .dump());
  seed("hf-config", "index-missing-shard.json",
       "5" + json{{"weight_map",
                   {{"w", "model-00001-of-00002.safetensors"},
                    {"x", "model-00002-of-00002.safetensors"}}}}
                 .dump());
}

// ---- episodes and ground truth ---------------------------------------------------------------

eval::EpisodeSet episode_set() {
  eval::EpisodeSet set;
  for (int k = 0; k < 2; ++k) {
    eval::Episode e;
    e.episode_id = 10 + k;
    e.trajectory_id = 4;
    e.scene_id = "edgevln/house_" + std::to_string(1000 + k);
    e.start_position = {1.5, 0.0, 2.25};
    e.start_rotation = {0.0, 0.7071, 0.0, 0.7071};
    e.goal_position = {4.0, 0.0, -1.0};
    e.goal_radius = 3.0;
    e.instruction_text = "Walk past the sofa and stop at the door.";
    e.instruction_tokens = {2, 5, 3, 0};
    e.reference_path = {{1.5, 0.0, 2.25}, {3.0, 0.0, 0.5}, {4.0, 0.0, -1.0}};
    e.geodesic_distance = 4.4;
    set.episodes.push_back(e);
  }
  set.vocab = {"<PAD>", "<UNK>", "walk", "past", "sofa", "door"};
  return set;
}

void episode_seeds() {
  const eval::EpisodeSet set = episode_set();
  for (const char* name : {"episodes.json", "episodes.json.gz"}) {
    const std::string path = scratch(name);
    eval::write_episodes(path, set);
    seed("episodes", name, slurp(path));
  }
  json bad = json::parse(slurp(scratch("episodes.json")));
  bad["episodes"][1]["episode_id"] = 10;  // the same id twice
  seed("episodes", "duplicate-id.json", bad.dump());
  bad = json::parse(slurp(scratch("episodes.json")));
  bad["episodes"][0]["reference_path"] = json::array();
  bad["episodes"][0]["info"]["geodesic_distance"] = -1;
  seed("episodes", "empty-path.json", bad.dump());
  const std::string gz = slurp(scratch("episodes.json.gz"));
  seed("episodes", "truncated.json.gz", gz.substr(0, gz.size() / 2));

  eval::GroundTruthMap gt;
  gt[10] = {{1, 1, 2, 1, 0}, 3, {{1.5, 0.0, 2.25}, {1.75, 0.0, 2.0}, {2.0, 0.0, 1.75}}};
  gt[11] = {{0}, 0, {{4.0, 0.0, -1.0}}};
  for (const char* name : {"gt.json", "gt.json.gz"}) {
    const std::string path = scratch(name);
    eval::write_ground_truth(path, gt);
    seed("ground-truth", name, slurp(path));
  }
  seed("ground-truth", "no-locations.json", R"({"7": {"actions": [1, 0], "locations": []}})");
  seed("ground-truth", "bad-id.json", R"({"x7": {"locations": [[0, 0, 0]]}})");
  seed("ground-truth", "not-object.json", "[1, 2, 3]");
}

// ---- frame directories -----------------------------------------------------------------------

void frame_directory_seeds(const std::string& data_dir) {
  json meta = json::parse(slurp(data_dir + "/bench-episode/meta.json"));
  meta["frame_count"] = 2;
  meta["width"] = 2;  // the size of the target's frames (fuzz-frame-directory.cpp)
  meta["height"] = 2;
  std::ifstream poses_in(data_dir + "/bench-episode/poses.jsonl");
  std::string line, two_poses;
  for (int k = 0; k < 2 && std::getline(poses_in, line); ++k) two_poses += line + "\n";
  const std::string nul(1, '\0');
  seed("frame-directory", "bench-two-frames", meta.dump(2) + nul + two_poses);
  seed("frame-directory", "poses-only", nul + two_poses);
  seed("frame-directory", "meta-only", meta.dump());
  seed("frame-directory", "three-poses",
       meta.dump() + nul + two_poses + two_poses.substr(0, two_poses.find('\n') + 1));
  json bad = json::parse(two_poses.substr(0, two_poses.find('\n')));
  bad["intrinsics"]["fx"] = -1;
  bad["camera_to_world"][3] = 1e39;
  seed("frame-directory", "bad-pose", nul + bad.dump() + "\n" + bad.dump() + "\n");
  json negative = meta;
  negative["frame_count"] = -2;
  negative["instruction"] = 5;
  seed("frame-directory", "bad-meta", negative.dump() + nul + two_poses);
}

// ---- images and request bodies ---------------------------------------------------------------

void append_bytes(void* context, void* data, int size) {
  static_cast<std::string*>(context)->append(static_cast<const char*>(data),
                                             static_cast<size_t>(size));
}

Image small_image(int w, int h) {
  Image image;
  image.width = w;
  image.height = h;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c)
        image.rgb.push_back(static_cast<uint8_t>((x * 40 + y * 25 + c * 90) & 0xFF));
  return image;
}

std::string jpeg(const Image& image) {
  std::string out;
  stbi_write_jpg_to_func(append_bytes, &out, image.width, image.height, 3, image.rgb.data(), 80);
  return out;
}

std::string base64(const std::string& bytes) {
  static const char* table = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const uint32_t v = static_cast<uint8_t>(bytes[i]) << 16 |
                       static_cast<uint8_t>(bytes[i + 1]) << 8 | static_cast<uint8_t>(bytes[i + 2]);
    for (int s = 18; s >= 0; s -= 6) out.push_back(table[(v >> s) & 63]);
  }
  if (i + 1 == bytes.size()) {
    const uint32_t v = static_cast<uint8_t>(bytes[i]) << 16;
    out += {table[(v >> 18) & 63], table[(v >> 12) & 63], '=', '='};
  } else if (i + 2 == bytes.size()) {
    const uint32_t v = static_cast<uint8_t>(bytes[i]) << 16 | static_cast<uint8_t>(bytes[i + 1])
                                                                  << 8;
    out += {table[(v >> 18) & 63], table[(v >> 12) & 63], table[(v >> 6) & 63], '='};
  }
  return out;
}

void image_and_request_seeds(const std::string& data_dir) {
  const std::string frame = slurp(data_dir + "/bench-episode/frames/000000.png");
  const std::string depth = slurp(data_dir + "/bench-episode/depth/000000.png");
  const std::string png = vision::encode_png(small_image(4, 3));
  const std::string jpg = jpeg(small_image(16, 8));
  seed("image", "bench-frame.png", frame);
  seed("image", "bench-depth16.png", depth);
  seed("image", "small.png", png);
  seed("image", "small.jpg", jpg);
  std::string bad_crc = png;
  bad_crc[bad_crc.size() - 20] ^= 0x55;  // inside the IDAT chunk: its CRC no longer holds
  seed("image", "bad-crc.png", bad_crc);
  seed("image", "truncated.png", png.substr(0, 40));
  seed("image", "truncated.jpg", jpg.substr(0, jpg.size() / 2));

  const std::string nul(1, '\0');
  seed("request", "eval-vln",
       "0" + json{{"reset", true}, {"instruction", "go to the door"}}.dump() + nul + jpg);
  seed("request", "eval-vln-no-reset", "0" + json{{"instruction", 3}}.dump() + nul + png);
  std::vector<float> metres = {1.0f, 2.5f, 0.0f, 4.0f, 1.5f, 3.0f};
  const std::string f32(reinterpret_cast<const char*>(metres.data()), metres.size() * 4);
  seed("request", "step-f32-depth",
       "1" + json{{"rgb", base64(png)},
                  {"depth",
                   {{"format", "f32_m"}, {"width", 3}, {"height", 2}, {"data", base64(f32)}}},
                  {"pose",
                   {{"position", {1.0, 0.0, 2.0}}, {"quaternion", {0.0, 0.7071, 0.0, 0.7071}}}},
                  {"intrinsics", {{"fx", 97.0}, {"fy", 97.0}, {"cx", 80.0}, {"cy", 60.0}}}}
                 .dump());
  std::vector<float> m = {1, 0, 0, 0.5f, 0, 1, 0, 1.25f, 0, 0, 1, 2, 0, 0, 0, 1};
  seed("request", "step-png16-depth",
       "1" + json{{"rgb", base64(jpg)},
                  {"depth", {{"format", "png16_mm"}, {"data", base64(depth)}}},
                  {"pose", {{"camera_to_world", m}}}}
                 .dump());
  seed("request", "step-bad-base64", "1" + json{{"rgb", "iVBORw0KGgo=*=="}}.dump());
  seed("request", "session", "2" + json{{"instruction", "walk to the kitchen"}}.dump());
  seed("request", "session-not-object", "2[\"walk\"]");
  seed("request", "base64", "3" + base64("any bytes at all\x01\x02"));
  seed("request", "base64-truncated", "3QUJDRA=A");
}

// ---- stop-head collections -------------------------------------------------------------------

void collection_seeds() {
  const std::string dir = scratch("collection");
  fs::remove_all(dir);
  stop::CollectionMeta meta;
  meta.episodes = "val_unseen.json.gz";
  meta.llm = "llm.gguf", meta.llm_sha256 = std::string(64, 'a');
  meta.vision = "vision.gguf", meta.vision_sha256 = std::string(64, 'b');
  meta.llm_width = 4, meta.llm_layers = 3, meta.tower_width = 3;
  meta.tap_layers = {1, 2};
  meta.run = {{"strategy", "fast"}};
  {
    stop::CollectionWriter writer(dir, "", meta);
    for (int k = 0; k < 2; ++k) {
      stop::CollectedEpisode e;
      e.episode_id = 20 + k;
      e.scene_id = "edgevln/house_1";
      e.decision_steps = {0, 2};
      e.distances = {4.0, 2.5};
      e.visible = {0, 1};
      e.positions = {{0, 0, 0}, {0.25, 0, 0}, {0.5, 0, 0}, {0.75, 0, 0}};
      e.position_distances = {4.0, 3.5, 2.5, 2.0};
      e.collision_steps = {1};
      e.gt_locations = {{0, 0, 0}, {1, 0, 0}};
      e.geodesic_distance = 4.0;
      e.result.episode_id = e.episode_id;
      e.result.scene_id = e.scene_id;
      e.result.steps = 3;
      e.result.actions = {1, 1, 0};
      const size_t floats = static_cast<size_t>(meta.llm_width) +
                            e.decisions() * static_cast<size_t>(meta.decision_width());
      writer.append(e, ramp(floats, 0.1f));
    }
  }
  const std::string nul(1, '\0');
  const std::string collection = slurp(dir + "/collection.json");
  const std::string episodes = slurp(dir + "/episodes.jsonl");
  const std::string features = slurp(dir + "/features.f32");
  seed("stop-collection", "two-episodes", collection + nul + episodes + nul + features);
  seed("stop-collection", "no-episodes", collection + nul + nul);
  seed("stop-collection", "features-truncated",
       collection + nul + episodes + nul + features.substr(0, features.size() - 8));
  const std::string first_line = episodes.substr(0, episodes.find('\n') + 1);
  seed("stop-collection", "torn-line",
       collection + nul + first_line + episodes.substr(first_line.size(), 30) + nul + features);
  json wrong = json::parse(collection);
  wrong["tap_layers"] = {0, 3};
  seed("stop-collection", "bad-taps", wrong.dump() + nul + episodes + nul + features);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: %s CORPUS_DIR DATA_DIR\n", argv[0]);
    return 2;
  }
  g_out = argv[1];
  const std::string data_dir = argv[2];
  try {
    gguf_seeds(data_dir);
    stop_head_seeds();
    checkpoint_seeds();
    safetensors_seeds();
    hf_config_seeds();
    episode_seeds();
    frame_directory_seeds(data_dir);
    image_and_request_seeds(data_dir);
    collection_seeds();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fuzz-make-seeds: %s\n", e.what());
    return 1;
  }
  fs::remove_all(fs::temp_directory_path() / "edgevln-fuzz-seeds");
  return 0;
}
