// The vision trainer: its labels, its graph against the inference encoder (forward) and against
// finite differences (backward), and its output read back by the encoder.
#include <edgevln/edgevln.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>

#include "common/atomic-file.h"
#include "model/gguf-file.h"
#include "model/inspect.h"
#include "sim/random-poses.h"
#include "sim/scene.h"
#include "test-support.h"
#include "train/reference-model.h"
#include "train/vision-labels.h"
#include "train/vision-trainer.h"

using namespace edgevln;
namespace fs = std::filesystem;

namespace {

// A random tower with F32 weights: tiny (112 px, 8x8 patches pooled to 4x4, tanh GELU in the
// tower, erf in the projector) or micro (42 px, 3x3 pooled to 2x2: interpolating weights).
std::string vision_file(const std::string& preset, uint64_t seed = 3) {
  model::SynthOptions o;
  o.vocab_path = test::qwen2_vocab();
  o.preset = preset;
  o.seed = seed;
  o.weight_type = GGML_TYPE_F32;
  o.ffn_type = GGML_TYPE_F32;
  o.write_llm = false;
  o.out_dir = test::scratch_dir("vision-train-" + preset + "-" + std::to_string(seed));
  return model::synthesize_backbone(o).vision_path;
}

struct Frames {
  std::vector<train::LabelledFrame> labelled;
  std::vector<Image> rgb;
};

Frames frames_of(const model::VisionConfig& config, int count) {
  const auto scene = sim::load_scene(sim::house_scene_id(12));
  const sim::CameraConfig camera = train::reference_camera();
  Frames f;
  for (const auto& pose : sim::random_free_poses(*scene, count, 7)) {
    f.labelled.push_back(train::render_labelled_frame(*scene, pose, camera, config));
    Image rgb;
    scene->renderer.render(pose, camera, &rgb, nullptr);
    f.rgb.push_back(rgb);
  }
  return f;
}

std::vector<const train::LabelledFrame*> pointers(const std::vector<train::LabelledFrame>& f) {
  std::vector<const train::LabelledFrame*> p;
  for (const auto& x : f) p.push_back(&x);
  return p;
}

// max |a - b| / max |b|
double relative_error(const std::vector<float>& a, const std::vector<float>& b) {
  double diff = 0, scale = 0;
  for (size_t i = 0; i < b.size(); ++i) {
    diff = std::max(diff, std::fabs(static_cast<double>(a[i]) - b[i]));
    scale = std::max(scale, std::fabs(static_cast<double>(b[i])));
  }
  return diff / scale;
}

}  // namespace

TEST(VisionLabels, TokensTakeTheSharesOfTheirPixels) {
  // A 160x120 frame squashed to 112x112: its left half is floor 1.2 m away, its right half the
  // teal wall of a kitchen 5 m away; the camera stands in the kitchen.
  model::VisionConfig config;
  config.image_size = 112;
  config.patch_size = 14;
  config.pooled_grid = 4;
  sim::SurfaceLabels labels;
  labels.width = 160;
  labels.height = 120;
  DepthImage depth;
  depth.width = 160;
  depth.height = 120;
  for (int v = 0; v < 120; ++v)
    for (int u = 0; u < 160; ++u) {
      const bool left = u < 80;
      labels.surface.push_back(left ? sim::kFloor : sim::kWall);
      labels.room.push_back(static_cast<uint8_t>(sim::RoomType::Kitchen));
      labels.colour.push_back(left ? sim::kNoLabel : sim::colour_class("teal"));
      depth.metres.push_back(left ? 1.2f : 5.0f);
    }
  const auto groups = train::label_groups();
  const auto targets =
      train::frame_targets(labels, depth, static_cast<int>(sim::RoomType::Kitchen), config);
  ASSERT_EQ(targets.size(), groups.size());
  const auto class_of = [&](size_t g, const std::string& name) {
    const auto& c = groups[g].classes;
    return static_cast<size_t>(std::find(c.begin(), c.end(), name) - c.begin());
  };
  for (size_t g = 0; g < groups.size(); ++g) {
    const size_t n = groups[g].classes.size();
    ASSERT_EQ(targets[g].size(), (groups[g].per_frame ? 1u : 16u) * n) << groups[g].name;
    for (size_t row = 0; row < targets[g].size() / n; ++row) {
      double sum = 0;
      for (size_t c = 0; c < n; ++c) sum += targets[g][row * n + c];
      EXPECT_NEAR(sum, 1.0, 1e-6) << groups[g].name << " row " << row;
    }
  }
  for (int q = 0; q < 16; ++q) {  // token columns 0-1 see the left half only
    const bool left = q % 4 < 2;
    const size_t n0 = groups[0].classes.size(), n2 = groups[2].classes.size(),
                 n3 = groups[3].classes.size();
    EXPECT_FLOAT_EQ(targets[0][q * n0 + class_of(0, left ? "floor" : "wall")], 1.0f) << q;
    EXPECT_FLOAT_EQ(targets[2][q * n2 + class_of(2, left ? "none" : "teal")], 1.0f) << q;
    EXPECT_FLOAT_EQ(targets[3][q * n3 + (left ? 2 : 6)], 1.0f) << q;  // 1-1.5 m, 4-6 m
    EXPECT_FLOAT_EQ(targets[1][q * groups[1].classes.size() + class_of(1, "kitchen")], 1.0f);
  }
  EXPECT_FLOAT_EQ(targets[4][class_of(4, "kitchen")], 1.0f);
  EXPECT_NE(test::error_of([&] { train::frame_targets(labels, depth, -1, config); }), "(no error)");
}

// The training graph's pooled rows are the encoder's tokens, frame by frame, for both GELU
// forms and both pooling shapes.
TEST(VisionTraining, ForwardEqualsTheInferenceEncoder) {
  for (const std::string preset : {"tiny", "micro"}) {
    const std::string path = vision_file(preset);
    RuntimeOptions runtime;
    runtime.threads = 1;
    auto encoder = VisionEncoder::load(path, runtime);
    train::VisionComputer computer(path, "all", 3, 0, 1);
    const Frames f = frames_of(computer.weights().config(), 3);
    std::vector<float> pooled;
    computer.compute(pointers(f.labelled), nullptr, nullptr, &pooled);
    const size_t per_frame = static_cast<size_t>(encoder->tokens_per_frame()) *
                             static_cast<size_t>(encoder->embedding_dim());
    ASSERT_EQ(pooled.size(), 3 * per_frame);
    for (size_t i = 0; i < 3; ++i) {
      const auto tokens = encoder->encode(f.rgb[i]);
      const std::vector<float> ours(pooled.begin() + static_cast<long>(i * per_frame),
                                    pooled.begin() + static_cast<long>((i + 1) * per_frame));
      const double error = relative_error(ours, tokens);
      std::printf("%s frame %zu: max relative error %.2e\n", preset.c_str(), i, error);
      EXPECT_LE(error, 1e-5) << preset << " frame " << i;
    }
  }
}

TEST(VisionTraining, BackwardMatchesFiniteDifferences) {
  const std::string path = vision_file("micro");
  train::VisionComputer computer(path, "all", 2, 0, 1);
  const Frames f = frames_of(computer.weights().config(), 2);
  const auto batch = pointers(f.labelled);
  train::AdamW optimizer(computer.trainable(), {});
  computer.compute(batch, &optimizer);
  const std::vector<std::string> probes = {"v.patch_embd.weight",
                                           "v.patch_embd.bias",
                                           "v.position_embd.weight",
                                           "v.blk.0.ln1.weight",
                                           "v.blk.0.ln1.bias",
                                           "v.blk.0.attn_q.weight",
                                           "v.blk.0.attn_q.bias",
                                           "v.blk.1.attn_v.weight",
                                           "v.blk.1.attn_out.weight",
                                           "v.blk.0.ln2.weight",
                                           "v.blk.1.ffn_up.weight",
                                           "v.blk.0.ffn_down.weight",
                                           "mm.0.weight",
                                           "mm.0.bias",
                                           "mm.2.weight",
                                           "mm.2.bias",
                                           "surface.weight",
                                           "place.weight",
                                           "depth.bias"};
  for (const std::string& name : probes) {
    ggml_tensor* t = nullptr;
    for (ggml_tensor* c : computer.trainable())
      if (name == c->name) t = c;
    ASSERT_NE(t, nullptr) << name;
    const auto& grad = optimizer.state_of(t).grad;
    size_t best = 0;
    for (size_t i = 0; i < grad.size(); ++i)
      if (std::fabs(grad[i]) > std::fabs(grad[best])) best = i;
    float& w = train::f32_data(t)[best];
    const float original = w;
    // The loss is a float near 10: steps below 1e-2 drown in its rounding.
    const float h = std::max(1e-2f, 1e-2f * std::fabs(original));
    w = original + h;
    const double up = computer.compute(batch, nullptr);
    w = original - h;
    const double down = computer.compute(batch, nullptr);
    w = original;
    const double numeric = (up - down) / (2.0 * static_cast<double>(h));
    std::printf("%-26s [%5zu] backward %+.6e  finite-diff %+.6e\n", name.c_str(), best, grad[best],
                numeric);
    EXPECT_GT(std::fabs(grad[best]), 1e-4) << name << ": gradient too small to check";
    EXPECT_NEAR(grad[best], numeric, 2e-2 * std::fabs(numeric) + 1e-4) << name;
  }
}

// A few steps of train_vision; the file it writes keeps the init's layout, inspect reads it,
// and the encoder's tokens of it are the trained graph's.
TEST(VisionTraining, TheTrainedFileIsWhatTheEncoderRuns) {
  const std::string init = vision_file("micro");
  const std::string dir = test::scratch_dir("vision-train-run");
  fs::remove_all(dir);
  train::VisionTrainOptions o;
  o.init_path = init;
  o.episodes_path = test::episodes_file("train", 4, 2, "vision-train-episodes");
  o.val_path = test::episodes_file("val_unseen", 2, 2, "vision-train-episodes");
  o.out_dir = dir;
  o.steps = 6;
  o.batch = 4;
  o.val_poses = 4;
  o.eval_every = 3;
  o.checkpoint_every = 2;
  o.warmup_steps = 1;
  o.optimizer.learning_rate = 3e-3f;
  o.camera = train::reference_camera();
  o.progress = false;
  const auto report = train::train_vision(o);
  EXPECT_EQ(report.steps, 6);
  ASSERT_EQ(report.vision_path, dir + "/vision.gguf");
  const model::InspectReport inspected = model::inspect_files({report.vision_path});
  EXPECT_TRUE(inspected.errors.empty()) << inspected.text;
  EXPECT_NE(inspected.text.find("vision: image 42"), std::string::npos) << inspected.text;
  EXPECT_NE(inspected.text.find("trained by train-vision: {"), std::string::npos) << inspected.text;

  model::GgufFile before(init), after(report.vision_path);
  ASSERT_EQ(before.tensors().size(), after.tensors().size());
  for (size_t i = 0; i < before.tensors().size(); ++i) {
    EXPECT_EQ(before.tensors()[i].name, after.tensors()[i].name);
    EXPECT_EQ(before.tensors()[i].shape, after.tensors()[i].shape);
  }
  RuntimeOptions runtime;
  runtime.threads = 1;
  auto trained = VisionEncoder::load(report.vision_path, runtime);
  auto untrained = VisionEncoder::load(init, runtime);
  train::VisionComputer reread(report.vision_path, "all", 1, 0, 1);
  const Frames f = frames_of(reread.weights().config(), 1);
  std::vector<float> pooled;
  reread.compute(pointers(f.labelled), nullptr, nullptr, &pooled);
  EXPECT_LE(relative_error(pooled, trained->encode(f.rgb[0])), 1e-5);
  EXPECT_GT(relative_error(pooled, untrained->encode(f.rgb[0])), 1e-3) << "nothing was trained";

  // Rerun: nothing left to do, the same file. Another seed in the same directory: refused.
  const std::string bytes = read_file(report.vision_path);
  train::train_vision(o);
  EXPECT_EQ(read_file(report.vision_path), bytes);
  o.seed = 1;
  EXPECT_NE(test::error_of([&] { train::train_vision(o); }).find("train-run.json"),
            std::string::npos);
}

TEST(VisionTraining, BadFilesGetClearErrors) {
  const std::string init = vision_file("micro");
  const std::string dir = test::scratch_dir("vision-train-bad");
  fs::remove_all(dir);
  fs::create_directories(dir);
  train::VisionTrainOptions o;
  o.init_path = init;
  o.episodes_path = test::episodes_file("train", 2, 2, "vision-train-episodes-bad");
  o.val_path = o.episodes_path;
  o.out_dir = dir;
  o.steps = 2;
  o.batch = 2;
  o.val_poses = 2;
  o.progress = false;
  // A truncated checkpoint names itself.
  write_file_atomic(dir + "/checkpoint.gguf", "GGUF\x03\x00");
  std::string error = test::error_of([&] { train::train_vision(o); });
  EXPECT_NE(error.find(dir + "/checkpoint.gguf"), std::string::npos) << error;
  // An LLM file is no vision file.
  fs::remove_all(dir);
  model::SynthOptions s;
  s.vocab_path = test::qwen2_vocab();
  s.preset = "micro";
  s.write_vision = false;
  s.out_dir = test::scratch_dir("vision-train-bad-llm");
  o.init_path = model::synthesize_backbone(s).llm_path;
  error = test::error_of([&] { train::train_vision(o); });
  EXPECT_NE(error.find(o.init_path), std::string::npos) << error;
  o.init_path = init;
  o.train = "everything";
  error = test::error_of([&] { train::train_vision(o); });
  EXPECT_NE(error.find("--train"), std::string::npos) << error;
}
