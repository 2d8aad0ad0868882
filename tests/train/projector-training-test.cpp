// The projector (and the last tower layers) trained with the LLM: rows computed from the recorded
// tower states equal the inference encoder's, ggml's backward through the pooling, the projector
// and a tower layer agrees with finite differences, training moves what it trains and nothing
// else, the exported vision file is what the encoder then runs, a resumed run is bit-identical,
// and bad input is named.
#include <edgevln/edgevln.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>

#include "common/atomic-file.h"
#include "eval/evaluator.h"
#include "model/gguf-file.h"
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
// image row's source, for a trainer of the projector and the last `tower_layers` tower layers
// (the micro tower runs 2), and the micro pair that encoded them.
struct Windows {
  model::SynthResult pair;
  int tower_layers = 0;
  std::vector<train::TrainingSequence> sequences;
  std::vector<int32_t> candidates;
};

Windows collect_expert_windows(int tower_layers) {
  Windows out;
  out.pair = test::micro_backbone(false, true);
  out.tower_layers = tower_layers;
  auto vision = VisionEncoder::load(out.pair.vision_path);
  auto llm = LanguageModel::load(out.pair.llm_path, LanguageModel::Options{});
  const train::WindowSequenceBuilder builder(*llm, window_options(), vision->tokens_per_frame(),
                                             vision->feature_layer() - tower_layers);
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
}

const Windows& expert_windows(int tower_layers = 0) {
  static const std::array<Windows, 3> by_layers = {
      collect_expert_windows(0), collect_expert_windows(1), collect_expert_windows(2)};
  return by_layers.at(static_cast<size_t>(tower_layers));
}

train::TrainerOptions options_for(const Windows& w, bool projector) {
  train::TrainerOptions o;
  o.threads = 1;
  o.candidates = w.candidates;
  o.optimizer.learning_rate = 1e-2f;
  o.accumulation = 2;
  if (projector) {
    o.projector_vision = w.pair.vision_path;
    o.tower_layers = w.tower_layers;
  }
  return o;
}

const model::TensorInfo& tensor_info(const model::GgufFile& file, const std::string& tensor) {
  const model::TensorInfo* info = file.find_tensor(tensor);
  if (!info) throw Error(file.path() + ": no tensor '" + tensor + "'");
  return *info;
}

int64_t elements(const std::string& gguf, const std::string& tensor) {
  const model::GgufFile file(gguf);
  int64_t n = 1;
  for (int64_t d : tensor_info(file, tensor).shape) n *= d;
  return n;
}

std::string tensor_bytes(const std::string& gguf, const std::string& tensor) {
  const model::GgufFile file(gguf);
  const model::TensorInfo& info = tensor_info(file, tensor);
  std::string bytes(info.bytes, '\0');
  file.read_tensor_data(info, bytes.data());
  return bytes;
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
  // From the tower's output (the projector alone trains), from the hidden state entering its
  // last layer (that layer trains too) and from the embeddings (both layers train).
  for (int tower_layers : {0, 1, 2}) {
    const Windows& w = expert_windows(tower_layers);
    ASSERT_GE(w.sequences.size(), 3u) << "the episode should span three windows";
    // Pruning dropped some memory rows: the sources pick rows, not whole frames.
    size_t partial = 0;
    for (const auto& s : w.sequences) {
      ASSERT_FALSE(s.frames.empty());
      ASSERT_EQ(s.frames_layer, 2 - tower_layers);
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
      std::printf(
          "tower layers %d, window %zu: %zu rows of %zu frames, row error %.2e, logit "
          "error %.2e\n",
          tower_layers, i, w.sequences[i].image_sources.size(), w.sequences[i].frames.size(), rows,
          logits);
      EXPECT_LE(rows, 1e-5) << "window " << i;
      EXPECT_LE(logits, 1e-4) << "window " << i;
    }
  }
}

TEST(ProjectorTraining, BackwardMatchesFiniteDifferences) {
  // The projector alone, then with the tower's last layer (the micro tower's layer 1), then
  // with both layers: layer 0's gradients come through layer 1's backward.
  const std::vector<std::string> projector = {"mm.0.weight", "mm.0.bias", "mm.2.weight",
                                              "mm.2.bias"};
  const std::vector<std::string> last_layer = {"v.blk.1.ln1.weight",     "v.blk.1.attn_q.weight",
                                               "v.blk.1.attn_v.bias",    "v.blk.1.attn_out.weight",
                                               "v.blk.1.ln2.bias",       "v.blk.1.ffn_up.weight",
                                               "v.blk.1.ffn_down.weight"};
  const std::vector<std::string> first_layer = {"v.blk.0.ln1.weight", "v.blk.0.attn_v.weight",
                                                "v.blk.0.ffn_down.weight"};
  for (int tower_layers : {0, 1, 2}) {
    const Windows& w = expert_windows(tower_layers);
    auto trainer = train::BackboneTrainer::create(w.pair.llm_path, options_for(w, true));
    std::vector<std::string> probes = tower_layers == 0   ? projector
                                      : tower_layers == 1 ? last_layer
                                                          : first_layer;
    if (tower_layers == 1) probes.insert(probes.begin(), projector.begin(), projector.end());
    // The first window (8 frames: the allocator puts gradients where the pooling matrix was
    // once read, so a second pass must set its inputs again) and the last (pruned memory rows).
    for (const auto* sequence : {&w.sequences.front(), &w.sequences.back()})
      for (const std::string& tensor : probes) {
        std::vector<int64_t> region;
        for (int64_t k = 0; k < elements(w.pair.vision_path, tensor); k += 5) region.push_back(k);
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
        // The loss is an F32: the difference quotient resolves no finer than a few of its ulps
        // over 2h (about 4e-5 here), which matters for the small attention gradients.
        const double resolution =
            4.0 * std::numeric_limits<float>::epsilon() * std::fabs(up) / (2.0 * double(h));
        std::printf("tower layers %d  %-24s [%5lld] backward %+.6e  finite-diff %+.6e (+-%.1e)\n",
                    tower_layers, tensor.c_str(), static_cast<long long>(region[best]), grads[best],
                    numeric, resolution);
        EXPECT_GT(std::fabs(grads[best]), 1e-4) << tensor << ": gradient too small to check";
        EXPECT_GT(std::fabs(grads[best]), 2 * resolution)
            << tensor << ": below the check's resolution";
        EXPECT_NEAR(grads[best], numeric, 2e-2 * std::fabs(numeric) + resolution) << tensor;
      }
  }
}

TEST(ProjectorTraining, TrainsExportsWhatTheEncoderRunsAndResumesBitIdentically) {
  for (int tower_layers : {0, 1}) {
    const Windows& w = expert_windows(tower_layers);
    const std::string dir = test::scratch_dir("projector-training-" + std::to_string(tower_layers));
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

    // What trains changed and nothing else: the embeddings and the tower layers before the
    // trained ones are the initial file's bytes.
    const std::string exported = dir + "/vision.gguf";
    for (const char* kept : {"v.patch_embd.weight", "v.position_embd.weight"})
      EXPECT_EQ(tensor_bytes(exported, kept), tensor_bytes(w.pair.vision_path, kept)) << kept;
    for (const char* layer0 : {"v.blk.0.attn_q.weight", "v.blk.0.ffn_down.weight"})
      EXPECT_EQ(tensor_bytes(exported, layer0), tensor_bytes(w.pair.vision_path, layer0));
    const bool layer1_same = tensor_bytes(exported, "v.blk.1.ffn_down.weight") ==
                             tensor_bytes(w.pair.vision_path, "v.blk.1.ffn_down.weight");
    EXPECT_EQ(layer1_same, tower_layers == 0) << "the last layer trains with tower_layers 1 only";
    EXPECT_NE(tensor_bytes(exported, "mm.2.weight"),
              tensor_bytes(w.pair.vision_path, "mm.2.weight"));

    // The exported file is the trained one: the encoder's rows of a frame equal the trainer's
    // rows from that frame's recorded tower state, and differ from the initial file's.
    auto initial = VisionEncoder::load(w.pair.vision_path);
    auto trained = VisionEncoder::load(exported);
    Image image;
    image.width = image.height = 42;
    image.rgb.resize(42 * 42 * 3);
    for (size_t i = 0; i < image.rgb.size(); ++i)
      image.rgb[i] = static_cast<uint8_t>((i * 37 + i / 126 * 11) % 251);
    const int features_layer = trained->feature_layer() - tower_layers;
    std::vector<float> features;
    const auto rows = trained->encode(image, nullptr, nullptr, &features, features_layer);
    const auto initial_rows = initial->encode(image);
    auto llm = LanguageModel::load(w.pair.llm_path, LanguageModel::Options{});
    const train::WindowSequenceBuilder builder(*llm, window_options(), trained->tokens_per_frame(),
                                               features_layer);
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
    EXPECT_TRUE(read_file(dir + "/resumed.gguf") == read_file(dir + "/straight.gguf"))
        << "tower layers " << tower_layers;
  }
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
               "trains 'mm.0.weight', which this trainer does not train");
  // And of a run that trains the last tower layer, either way.
  const Windows& tower = expert_windows(1);
  auto with_layer = train::BackboneTrainer::create(w.pair.llm_path, options_for(tower, true));
  with_layer->save_checkpoint(dir + "/tower.gguf");
  expect_error([&] { joint->load_checkpoint(dir + "/tower.gguf"); }, "trains 'v.blk.1.");
  expect_error([&] { frozen->load_checkpoint(dir + "/tower.gguf"); },
               "which this trainer does not");
  expect_error([&] { with_layer->load_checkpoint(dir + "/joint.gguf"); }, "v.blk.1.");

  // Tower layers without the projector, past the tower, or sequences recorded for another.
  auto layers_alone = options_for(w, false);
  layers_alone.tower_layers = 1;
  expect_error([&] { train::BackboneTrainer::create(w.pair.llm_path, layers_alone); },
               "tower_layers 1 without projector_vision");
  auto too_many = options_for(tower, true);
  too_many.tower_layers = 3;
  expect_error([&] { train::BackboneTrainer::create(w.pair.llm_path, too_many); },
               "tower_layers 3, expected 0..2");
  expect_error([&] { with_layer->forward(w.sequences.front()); }, "frames_layer 2, expected 1");
  expect_error([&] { joint->forward(tower.sequences.front()); }, "frames_layer 1, expected 2");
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
