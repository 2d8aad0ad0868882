// Training end to end: overfitting a few sequences and reading the result back through
// llama.cpp, bit-identical resumption from a checkpoint, and clear errors for bad input.
#include <edgevln/edgevln.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>

#include "model/gguf-file.h"
#include "train-fixtures.h"
#include "train/backbone-trainer.h"
#include "train/sequence-segments.h"

using namespace edgevln;

namespace {

std::vector<train::TrainingSequence> training_set(int count, uint64_t seed) {
  std::vector<train::TrainingSequence> set;
  for (int i = 0; i < count; ++i)
    set.push_back(test::synthetic_sequence(seed + static_cast<uint64_t>(i), 2, 10, 8, 64));
  return set;
}

train::TrainerOptions answer_options() {
  train::TrainerOptions options;
  options.threads = 1;
  options.candidates = test::kAnswerTokens;
  return options;
}

bool same_bytes(const std::string& a, const std::string& b) {
  std::ifstream fa(a, std::ios::binary), fb(b, std::ios::binary);
  return std::equal(std::istreambuf_iterator<char>(fa), std::istreambuf_iterator<char>(),
                    std::istreambuf_iterator<char>(fb), std::istreambuf_iterator<char>());
}

}  // namespace

TEST(BackboneTrainer, OverfitsAndTheExportedModelAnswersTheLabels) {
  for (bool tied : {false, true}) {
    auto options = answer_options();
    options.optimizer.learning_rate = 3e-3f;
    options.optimizer.clip_norm = 1.0f;
    auto trainer = train::BackboneTrainer::create(test::micro_backbone(tied).llm_path, options);
    const auto set = training_set(4, 100);
    const double initial = trainer->evaluate(set).mean_loss;
    train::EpochStats stats;
    for (int e = 0; e < 80 && (e == 0 || stats.mean_loss > 0.01); ++e)
      stats = trainer->train_epoch(set);
    const auto after = trainer->evaluate(set);
    std::printf("tied=%d: loss %.3f -> %.4f after %lld epochs, accuracy %.2f\n", tied, initial,
                after.mean_loss, static_cast<long long>(trainer->epoch()), after.accuracy);
    EXPECT_LT(after.mean_loss, 0.05);
    EXPECT_EQ(after.accuracy, 1.0);

    const std::string exported = test::scratch_dir("train") + "/overfit.gguf";
    trainer->export_gguf(exported);  // Q4_0 token_embd
    {
      model::GgufFile file(exported);
      EXPECT_EQ(file.find_tensor("token_embd.weight")->type, GGML_TYPE_Q4_0);
      EXPECT_EQ(file.find_tensor("output.weight") != nullptr, !tied);
      EXPECT_EQ(file.get_string_or("edgevln.synth.recipe", "none"), "none");
    }
    LanguageModel::Options lm_options;
    lm_options.context = 256;
    auto llm = LanguageModel::load(exported, lm_options);
    for (const auto& s : set) {
      const int n = static_cast<int>(s.tokens.size());
      llm->truncate(0);
      llm->append(train::to_segments(s, 64, false), LogitRows{n, 0});
      for (size_t i = 0; i < s.labels.size(); ++i) {
        const float* row = llm->logit_row(s.label_positions[i]);
        int32_t best = test::kAnswerTokens[0];
        for (int32_t t : test::kAnswerTokens)
          if (row[t] > row[best]) best = t;
        EXPECT_EQ(best, s.labels[i]) << "label row " << i;
      }
    }
  }
}

TEST(BackboneTrainer, ResumingFromACheckpointIsBitIdentical) {
  auto options = answer_options();
  options.seed = 9;
  options.accumulation = 2;
  options.optimizer.weight_decay = 0.01f;
  options.optimizer.clip_norm = 0.5f;
  const std::string init = test::micro_backbone().llm_path;
  const std::string dir = test::scratch_dir("train");
  const auto set = training_set(5, 200);  // odd: each epoch ends on a 1-sequence step
  train::LearningRateSchedule schedule;   // 3 steps per epoch: warm-up, then decay over both
  schedule.shape = train::LearningRateSchedule::Shape::Cosine;
  schedule.steps = 6;
  schedule.warmup_steps = 2;

  auto straight = train::BackboneTrainer::create(init, options);
  straight->set_schedule(schedule);
  std::vector<train::EpochStats> expected;
  for (int e = 0; e < 2; ++e)
    expected.push_back(straight->train_epoch(set, [&](const train::TrainProgress& p) {
      if (p.epoch == 1 && p.done == 2) {
        ASSERT_TRUE(p.step_taken);
        straight->save_checkpoint(dir + "/mid.ckpt");
      }
    }));
  straight->save_checkpoint(dir + "/straight.ckpt");

  auto resumed = train::BackboneTrainer::create(init, options);
  resumed->set_schedule(schedule);
  resumed->load_checkpoint(dir + "/mid.ckpt");
  EXPECT_EQ(resumed->epoch(), 1);
  const auto stats = resumed->train_epoch(set);
  resumed->save_checkpoint(dir + "/resumed.ckpt");
  EXPECT_EQ(stats.mean_loss, expected[1].mean_loss);
  EXPECT_EQ(stats.accuracy, expected[1].accuracy);
  EXPECT_EQ(resumed->step(), straight->step());
  EXPECT_TRUE(same_bytes(dir + "/straight.ckpt", dir + "/resumed.ckpt"))
      << "weights, moments and counters must match the uninterrupted run";

  auto other_seed = options;
  other_seed.seed = 10;
  EXPECT_THROW(train::BackboneTrainer::create(init, other_seed)->load_checkpoint(dir + "/mid.ckpt"),
               Error);
}

// The trainer can learn what only the image rows tell: the same text, and image rows that lean
// one way or the other, decide between two answers; fresh sequences are then answered right.
TEST(BackboneTrainer, LearnsAnAnswerThatOnlyTheImageDecides) {
  const int n_embd = 64;
  std::vector<float> direction(n_embd);
  uint64_t state = 77;
  auto uniform = [&] { return static_cast<float>(splitmix64(&state) >> 11) * 0x1.0p-53f * 2 - 1; };
  for (float& d : direction) d = uniform();
  auto sequence = [&](bool leans_left) {
    train::TrainingSequence s;
    s.tokens = {151644, 1000, 2000, 3000, 4000, 5000};
    for (int r = 0; r < 4; ++r) {
      s.tokens.push_back(-1);
      for (int k = 0; k < n_embd; ++k)
        s.image_rows.push_back(0.5f * (leans_left ? -1.0f : 1.0f) * direction[k] +
                               0.5f * uniform());
    }
    s.tokens.insert(s.tokens.end(), {151645, 151644, 77091, 198});
    s.label_positions = {static_cast<int>(s.tokens.size()) - 1};
    s.labels = {leans_left ? test::kAnswerTokens[1] : test::kAnswerTokens[0]};
    return s;
  };
  std::vector<train::TrainingSequence> train_set, fresh;
  for (int i = 0; i < 32; ++i) train_set.push_back(sequence(i % 2 == 0));
  for (int i = 0; i < 32; ++i) fresh.push_back(sequence(i % 3 == 0));
  auto options = answer_options();
  options.optimizer.learning_rate = 3e-3f;
  auto trainer = train::BackboneTrainer::create(test::micro_backbone().llm_path, options);
  const auto before = trainer->evaluate(fresh);
  for (int e = 0; e < 10; ++e) trainer->train_epoch(train_set);
  const auto after = trainer->evaluate(fresh);
  std::printf("fresh sequences: accuracy %.2f -> %.2f, loss %.3f -> %.3f\n", before.accuracy,
              after.accuracy, before.mean_loss, after.mean_loss);
  EXPECT_EQ(after.accuracy, 1.0);
}

// The weighted objective, from two unweighted trainers' numbers: each keyframe label counts K
// times in the loss and in the gradient, and statistics stay per label.
TEST(BackboneTrainer, AKeyframeLabelCountsKeyframeWeightTimes) {
  const int weight = 3;
  const std::string init = test::micro_backbone().llm_path;
  auto plain = train::BackboneTrainer::create(init, answer_options());
  auto weighted_options = answer_options();
  weighted_options.keyframe_weight = weight;
  auto weighted = train::BackboneTrainer::create(init, weighted_options);

  auto sequence = test::synthetic_sequence(7, 2, 6, 4, 64);
  sequence.keyframes.assign(sequence.labels.size(), 0);
  train::TrainingSequence keys = sequence;  // the keyframe labels alone
  keys.label_positions.clear();
  keys.labels.clear();
  keys.keyframes.clear();
  for (size_t i : {0u, 3u, 6u}) {
    sequence.keyframes[i] = 1;
    keys.label_positions.push_back(sequence.label_positions[i]);
    keys.labels.push_back(sequence.labels[i]);
  }
  const double n = double(sequence.labels.size()), k = double(keys.labels.size());
  const double total = n + (weight - 1) * k;

  const auto all = plain->forward(sequence);
  const auto only_keys = plain->forward(keys);
  EXPECT_NEAR(weighted->forward(sequence).loss,
              (n * all.loss + (weight - 1) * k * only_keys.loss) / total, 1e-5);
  EXPECT_EQ(weighted->forward(sequence).logits, all.logits);  // one row per label
  const auto plain_stats = plain->evaluate({sequence});
  const auto weighted_stats = weighted->evaluate({sequence});
  EXPECT_NEAR(weighted_stats.mean_loss, plain_stats.mean_loss, 1e-6);
  EXPECT_NEAR(weighted_stats.mean_loss, all.loss, 1e-5);
  EXPECT_EQ(weighted_stats.labels, static_cast<int64_t>(n));
  EXPECT_EQ(weighted_stats.keyframe_labels, 3);

  std::vector<int64_t> indices;
  for (int64_t i = 0; i < 64 * 64; i += 97) indices.push_back(i);
  for (const char* tensor : {"blk.0.attn_q.weight", "blk.1.ffn_down.weight"}) {
    const auto g_all = plain->gradient(sequence, tensor, indices);
    const auto g_keys = plain->gradient(keys, tensor, indices);
    const auto g_weighted = weighted->gradient(sequence, tensor, indices);
    for (size_t j = 0; j < indices.size(); ++j) {
      const double expected = (n * g_all[j] + (weight - 1) * k * g_keys[j]) / total;
      EXPECT_NEAR(g_weighted[j], expected, 1e-4 * std::fabs(expected) + 1e-7)
          << tensor << "[" << indices[j] << "]";
    }
  }
}

TEST(LearningRateSchedule, WarmsUpLinearlyThenFollowsAHalfCosine) {
  train::LearningRateSchedule s;
  EXPECT_EQ(s.factor(1), 1.0f);  // constant by default
  EXPECT_EQ(s.factor(1000), 1.0f);
  s.first_step = 100;  // a later round: 100 steps before it
  s.warmup_steps = 4;
  EXPECT_FLOAT_EQ(s.factor(101), 0.25f);
  EXPECT_FLOAT_EQ(s.factor(103), 0.75f);
  EXPECT_FLOAT_EQ(s.factor(104), 1.0f);
  EXPECT_FLOAT_EQ(s.factor(500), 1.0f);
  s.shape = train::LearningRateSchedule::Shape::Cosine;
  s.steps = 24;
  s.final_fraction = 0.1f;
  EXPECT_FLOAT_EQ(s.factor(102), 0.5f);   // warm-up only
  EXPECT_FLOAT_EQ(s.factor(104), 1.0f);   // the peak: decay starts after the warm-up
  EXPECT_FLOAT_EQ(s.factor(114), 0.55f);  // half-way through the decay: (1 + 0.1) / 2
  EXPECT_FLOAT_EQ(s.factor(109), 0.1f + 0.9f * 0.5f * (1.0f + std::cos(3.14159265f / 4)));
  EXPECT_FLOAT_EQ(s.factor(124), 0.1f);  // the phase's last step
  EXPECT_FLOAT_EQ(s.factor(200), 0.1f);
}

TEST(BackboneTrainer, BadInputGivesClearErrors) {
  auto expect_error = [](auto&& action, const std::string& fragment) {
    try {
      action();
      ADD_FAILURE() << "no error, expected one mentioning " << fragment;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
  };
  expect_error([] { train::BackboneTrainer::create("/nonexistent/llm.gguf", {}); },
               "/nonexistent/llm.gguf");
  auto trainer = train::BackboneTrainer::create(test::micro_backbone().llm_path, answer_options());
  auto short_rows = test::synthetic_sequence(1, 1, 4, 2, 64);
  short_rows.image_rows.resize(short_rows.image_rows.size() - 1);
  expect_error([&] { trainer->evaluate({short_rows}); }, "image_rows");
  auto far_label = test::synthetic_sequence(1, 1, 4, 2, 64);
  far_label.label_positions.back() = static_cast<int>(far_label.tokens.size());
  expect_error([&] { trainer->train_epoch({far_label}); }, "label_positions[4]");
  auto wrong_label = test::synthetic_sequence(1, 1, 4, 2, 64);
  wrong_label.labels[0] = 42;
  expect_error([&] { trainer->forward(wrong_label); }, "candidate");
  expect_error([&] { trainer->load_checkpoint(test::micro_backbone().llm_path); },
               "edgevln.checkpoint.kind");
  auto odd_keyframes = test::synthetic_sequence(1, 1, 4, 2, 64);
  odd_keyframes.keyframes = {1, 0};
  expect_error([&] { trainer->evaluate({odd_keyframes}); }, "keyframe marks");
  auto no_weight = answer_options();
  no_weight.keyframe_weight = 0;
  expect_error([&] { train::BackboneTrainer::create(test::micro_backbone().llm_path, no_weight); },
               "keyframe weight");
  auto bad_candidates = answer_options();
  bad_candidates.candidates.push_back(152064);
  expect_error(
      [&] { train::BackboneTrainer::create(test::micro_backbone().llm_path, bad_candidates); },
      "152064");
}
