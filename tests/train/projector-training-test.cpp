// The projector trained with the LLM: rows computed from the recorded tower output equal the
// inference encoder's, ggml's backward through the pooling and the projector agrees with finite
// differences, training moves the projector and the exported vision file is what the encoder
// then runs, a resumed run is bit-identical, and bad input is named.
#include <edgevln/edgevln.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "common/atomic-file.h"
#include "eval/evaluator.h"
#include "train-fixtures.h"
#include "train/backbone-trainer.h"
#include "train/window-collection.h"
#include "train/window-sequences.h"

using namespace edgevln;
namespace fs = std::filesystem;

namespace {

DriverOptions window_options() {
  DriverOptions o;
  o.strategy = DriverOptions::Strategy::Faithful;
  o.constrain_to_actions = true;
  o.min_chunk_actions = o.max_chunk_actions = 4;
  o.prune.voxel_size_m = 1.0f;  // coarse voxels, so that memory frames lose rows
  return o;
}

// Expert windows of the longest of 40 val_unseen episodes (three windows or more), with each
// image row's source, and the micro pair that encoded them.
struct Windows {
  model::SynthResult pair;
  std::vector<train::TrainingSequence> sequences;
  std::vector<int32_t> candidates;
};

const Windows& expert_windows() {
  static const Windows w = [] {
    Windows out;
    out.pair = test::micro_backbone(false, true);
    auto vision = VisionEncoder::load(out.pair.vision_path);
    auto llm = LanguageModel::load(out.pair.llm_path, LanguageModel::Options{});
    const train::WindowSequenceBuilder builder(*llm, window_options(), vision->tokens_per_frame(),
                                               true);
    const auto set = test::generated_episodes("val_unseen", 40, 3);
    eval::Episode longest = set.episodes.front();
    for (const auto& e : set.episodes)
      if (e.geodesic_distance > longest.geodesic_distance) longest = e;
    eval::EvalOptions rollout;
    rollout.camera.width = 64;
    rollout.camera.height = 48;
    rollout.progress = false;
    rollout.max_steps = 100;
    train::collect_windows({longest}, *vision, nullptr, {}, builder, rollout, "", false,
                           &out.sequences);
    out.candidates = builder.candidate_tokens();
    return out;
  }();
  return w;
}

train::TrainerOptions options_for(const Windows& w, bool projector) {
  train::TrainerOptions o;
  o.threads = 1;
  o.candidates = w.candidates;
  o.optimizer.learning_rate = 1e-2f;
  o.accumulation = 2;
  if (projector) o.projector_vision = w.pair.vision_path;
  return o;
}

double max_relative_error(const std::vector<float>& got, const std::vector<float>& want) {
  float scale = 0;
  for (float v : want) scale = std::max(scale, std::fabs(v));
  double worst = 0;
  for (size_t i = 0; i < want.size(); ++i)
    worst = std::max(worst, double(std::fabs(got[i] - want[i])) / double(scale));
  return worst;
}

}  // namespace

TEST(ProjectorTraining, RowsFromTowerFeaturesAreTheEncodersRows) {
  const Windows& w = expert_windows();
  ASSERT_GE(w.sequences.size(), 3u) << "the episode should span three windows";
  // Pruning dropped some memory rows: the sources pick rows, not whole frames.
  size_t partial = 0;
  for (const auto& s : w.sequences) {
    ASSERT_FALSE(s.frames.empty());
    ASSERT_EQ(s.image_sources.size(), s.image_rows.size() / 64);
    partial += s.image_sources.size() % 4 != 0 || s.image_sources.size() < s.frames.size() * 4;
  }
  EXPECT_GT(partial, 0u) << "no memory row was pruned; the check covers whole frames only";
  auto frozen = train::BackboneTrainer::create(w.pair.llm_path, options_for(w, false));
  auto joint = train::BackboneTrainer::create(w.pair.llm_path, options_for(w, true));
  for (size_t i = 0; i < w.sequences.size(); ++i) {
    const auto a = frozen->forward(w.sequences[i]);
    const auto b = joint->forward(w.sequences[i]);
    EXPECT_EQ(a.image_rows, w.sequences[i].image_rows);
    ASSERT_EQ(b.image_rows.size(), w.sequences[i].image_rows.size());
    const double rows = max_relative_error(b.image_rows, w.sequences[i].image_rows);
    const double logits = max_relative_error(b.logits, a.logits);
    std::printf("window %zu: %zu rows of %zu frames, row error %.2e, logit error %.2e\n", i,
                w.sequences[i].image_sources.size(), w.sequences[i].frames.size(), rows, logits);
    EXPECT_LE(rows, 1e-5) << "window " << i;
    EXPECT_LE(logits, 1e-4) << "window " << i;
  }
}

TEST(ProjectorTraining, BackwardMatchesFiniteDifferences) {
  const Windows& w = expert_windows();
  auto trainer = train::BackboneTrainer::create(w.pair.llm_path, options_for(w, true));
  // mm.0 maps the tower's 32 to 64, mm.2 the 64 to the LLM's 64.
  const std::vector<std::pair<std::string, int64_t>> probes = {
      {"mm.0.weight", 64 * 32}, {"mm.0.bias", 64}, {"mm.2.weight", 64 * 64}, {"mm.2.bias", 64}};
  // The first window (8 frames: the allocator puts gradients where the pooling matrix was once
  // read, so a second pass must set its inputs again) and the last (pruned memory rows).
  for (const auto* sequence : {&w.sequences.front(), &w.sequences.back()})
    for (const auto& [tensor, size] : probes) {
      std::vector<int64_t> region;
      for (int64_t k = 0; k < size; k += 5) region.push_back(k);
      const auto grads = trainer->gradient(*sequence, tensor, region);
      size_t best = 0;
      for (size_t i = 1; i < grads.size(); ++i)
        if (std::fabs(grads[i]) > std::fabs(grads[best])) best = i;
      float& weight = trainer->weight(tensor, region[best]);
      const float original = weight;
      const float h = 1e-2f * std::max(1.0f, std::fabs(original));
      weight = original + h;
      const double up = trainer->forward(*sequence).loss;
      weight = original - h;
      const double down = trainer->forward(*sequence).loss;
      weight = original;
      const double numeric = (up - down) / (2.0 * double(h));
      std::printf("%-12s [%5lld] backward %+.6e  finite-diff %+.6e\n", tensor.c_str(),
                  static_cast<long long>(region[best]), grads[best], numeric);
      EXPECT_GT(std::fabs(grads[best]), 1e-4) << tensor << ": gradient too small to check";
      EXPECT_NEAR(grads[best], numeric, 2e-2 * std::fabs(numeric) + 1e-5) << tensor;
    }
}

TEST(ProjectorTraining, TrainsExportsWhatTheEncoderRunsAndResumesBitIdentically) {
  const Windows& w = expert_windows();
  const std::string dir = test::scratch_dir("projector-training");
  fs::remove_all(dir);
  fs::create_directories(dir);
  const auto options = options_for(w, true);

  auto straight = train::BackboneTrainer::create(w.pair.llm_path, options);
  const double before = straight->evaluate(w.sequences).mean_loss;
  for (int e = 0; e < 3; ++e) straight->train_epoch(w.sequences);
  const double after = straight->evaluate(w.sequences).mean_loss;
  EXPECT_LT(after, before);
  straight->save_checkpoint(dir + "/straight.gguf");
  straight->export_vision_gguf(dir + "/vision.gguf");

  // The exported projector is the trained one: the encoder's rows of a frame equal the
  // trainer's rows from that frame's tower output, and differ from the initial file's.
  auto initial = VisionEncoder::load(w.pair.vision_path);
  auto trained = VisionEncoder::load(dir + "/vision.gguf");
  Image image;
  image.width = image.height = 42;
  image.rgb.resize(42 * 42 * 3);
  for (size_t i = 0; i < image.rgb.size(); ++i)
    image.rgb[i] = static_cast<uint8_t>((i * 37 + i / 126 * 11) % 251);
  std::vector<float> features;
  const auto rows = trained->encode(image, nullptr, nullptr, &features);
  const auto initial_rows = initial->encode(image);
  auto llm = LanguageModel::load(w.pair.llm_path, LanguageModel::Options{});
  const train::WindowSequenceBuilder builder(*llm, window_options(), trained->tokens_per_frame(),
                                             true);
  const auto turn = builder.frame_turn(rows, Action::Forward,
                                       std::make_shared<const std::vector<float>>(features));
  EXPECT_LE(max_relative_error(straight->forward(turn).image_rows, rows), 1e-5);
  EXPECT_GT(max_relative_error(initial_rows, rows), 1e-3) << "training left the projector";

  // Interrupted after the first epoch's checkpoint, resumed by a new trainer: the same bits.
  {
    auto first = train::BackboneTrainer::create(w.pair.llm_path, options);
    first->train_epoch(w.sequences);
    first->save_checkpoint(dir + "/epoch1.gguf");
  }
  auto resumed = train::BackboneTrainer::create(w.pair.llm_path, options);
  resumed->load_checkpoint(dir + "/epoch1.gguf");
  for (int e = 1; e < 3; ++e) resumed->train_epoch(w.sequences);
  resumed->save_checkpoint(dir + "/resumed.gguf");
  EXPECT_TRUE(read_file(dir + "/resumed.gguf") == read_file(dir + "/straight.gguf"));
}

TEST(ProjectorTraining, BadInputNamesTheProblem) {
  const Windows& w = expert_windows();
  const std::string dir = test::scratch_dir("projector-training-bad");
  fs::remove_all(dir);
  fs::create_directories(dir);
  auto expect_error = [](const std::function<void()>& f, const std::string& fragment) {
    try {
      f();
      ADD_FAILURE() << "no error; expected one holding '" << fragment << "'";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
  };
  // A vision file whose projection does not fit the LLM's width.
  const auto tiny = test::tiny_backbone();
  auto wrong = options_for(w, true);
  wrong.projector_vision = tiny.vision_path;
  expect_error([&] { train::BackboneTrainer::create(w.pair.llm_path, wrong); }, tiny.vision_path);

  // Checkpoints of the other kind of run.
  auto frozen = train::BackboneTrainer::create(w.pair.llm_path, options_for(w, false));
  frozen->save_checkpoint(dir + "/frozen.gguf");
  auto joint = train::BackboneTrainer::create(w.pair.llm_path, options_for(w, true));
  joint->save_checkpoint(dir + "/joint.gguf");
  expect_error([&] { joint->load_checkpoint(dir + "/frozen.gguf"); }, "mm.0.weight");
  expect_error([&] { frozen->load_checkpoint(dir + "/joint.gguf"); },
               "trains the projector with the LLM");
  expect_error([&] { frozen->export_vision_gguf(dir + "/vision.gguf"); }, "trains no projector");
  EXPECT_FALSE(fs::exists(dir + "/vision.gguf"));

  // Sequences whose sources do not fit.
  train::TrainingSequence no_sources = w.sequences.front();
  no_sources.image_sources.clear();
  expect_error([&] { joint->forward(no_sources); }, "image row sources");
  train::TrainingSequence out_of_range = w.sequences.front();
  out_of_range.image_sources.back() = static_cast<int32_t>(out_of_range.frames.size() * 4);
  expect_error([&] { joint->forward(out_of_range); }, "image_sources[");
  train::TrainingSequence short_frame = w.sequences.front();
  short_frame.frames[0] = std::make_shared<const std::vector<float>>(7, 0.0f);
  expect_error([&] { joint->forward(short_frame); }, "frames[0] holds 7 floats");
}
