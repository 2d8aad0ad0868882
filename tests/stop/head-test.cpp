// The stop heads' arithmetic: sizes at the StreamVLN-8B shape, the file format, inference
// against the training graph (LATTE incrementally against a full recompute with its buffer
// wrapping), ggml's backward against finite differences, an overfit, and the trigger.
#include <edgevln/edgevln.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "common/splitmix64.h"
#include "model/gguf-file.h"
#include "stop/head-dataset.h"
#include "stop/head-file.h"
#include "stop/head-inputs.h"
#include "stop/head-trainer.h"
#include "stop/stop-trigger.h"
#include "test-support.h"

using namespace edgevln;
using namespace edgevln::stop;

namespace {

float uniform(uint64_t* state, float lo, float hi) {
  const double u = static_cast<double>(splitmix64(state) >> 11) * (1.0 / 9007199254740992.0);
  return lo + static_cast<float>(u) * (hi - lo);
}

// A head of `kind` at small widths, its input statistics random too (so standardisation is
// exercised), as a file.
HeadFile small_head(HeadKind kind, uint64_t seed, int hidden = 48, int vision = 24) {
  HeadConfig c = default_head_config(kind, hidden, vision, /*tap_layer=*/3);
  c.mlp_widths = {32, 16};
  c.latte.width = 32;
  c.latte.heads = 4;
  c.latte.ffn = 64;
  c.latte.buffer = 64;
  c.latte.average = 16;
  if (kind == HeadKind::MlpVision) c.loss = Loss::AsymmetricMse;
  HeadFile head{c, initial_weights(c, seed)};
  const auto specs = head_parameters(c);
  uint64_t state = seed * 31 + 7;
  for (size_t i = 0; i < specs.size(); ++i) {
    for (float& v : head.weights.tensors[i]) {
      if (specs[i].name.find(".mean") != std::string::npos) v = uniform(&state, -0.5f, 0.5f);
      if (specs[i].name.find(".scale") != std::string::npos) v = uniform(&state, 0.5f, 2.0f);
      // Biases and norms away from their initial values, so every parameter matters.
      if (specs[i].init != ParameterSpec::Init::Matrix && specs[i].trainable)
        v += uniform(&state, -0.2f, 0.2f);
    }
  }
  return head;
}

// An episode of random decisions (inputs of every group the head reads, random targets).
HeadEpisode random_episode(const HeadConfig& c, int decisions, uint64_t seed) {
  HeadEpisode e;
  e.episode_id = static_cast<int64_t>(seed);
  e.decisions = decisions;
  uint64_t state = seed;
  for (InputGroup g : input_groups(c)) {
    const int width = group_width(c, g);
    std::vector<float> rows(static_cast<size_t>(decisions) * width);
    if (g == InputGroup::Instruction) {  // one instruction per episode
      std::vector<float> one(static_cast<size_t>(width));
      for (float& v : one) v = uniform(&state, -1, 1);
      for (int k = 0; k < decisions; ++k)
        std::copy(one.begin(), one.end(), rows.begin() + k * width);
    } else {
      for (float& v : rows) v = uniform(&state, -1, 1);
    }
    e.groups.push_back(std::move(rows));
  }
  for (int k = 0; k < decisions; ++k) e.targets.push_back(uniform(&state, 0, 1));
  return e;
}

std::string write_head(const HeadFile& head, const std::string& name) {
  const std::string path = test::scratch_dir("stop-head") + "/" + name + ".gguf";
  write_head_file(path, head);
  return path;
}

double max_abs_difference(const std::vector<float>& a, const std::vector<float>& b) {
  double m = 0;
  for (size_t i = 0; i < a.size(); ++i) m = std::max(m, std::fabs(double(a[i]) - double(b[i])));
  return m;
}

constexpr HeadKind kMlpKinds[] = {HeadKind::MlpVision, HeadKind::MlpConcat, HeadKind::MlpFilm,
                                  HeadKind::MlpHidden};

}  // namespace

// The paper pins the heads' shapes by their sizes at the StreamVLN-8B widths (3584 and 1152).
TEST(StopHead, SizesAtTheStreamVln8bShapeAreThePapers) {
  const struct {
    HeadKind kind;
    double paper_mb;
  } expected[] = {{HeadKind::Latte, 8.2},
                  {HeadKind::MlpVision, 5.8},
                  {HeadKind::MlpConcat, 20.5},
                  {HeadKind::MlpFilm, 38.8},
                  {HeadKind::MlpHidden, 15.7}};
  for (const auto& e : expected) {
    const HeadConfig c = default_head_config(e.kind, 3584, 1152, 24);
    const double mb = static_cast<double>(trainable_parameter_count(c)) * 4 / 1e6;
    std::printf("%-11s %.2f MB (paper %.1f MB)\n", kind_name(e.kind), mb, e.paper_mb);
    EXPECT_NEAR(mb, e.paper_mb, 0.06) << kind_name(e.kind);
  }
}

TEST(StopHead, FileRoundTripsAndInspectShowsIt) {
  for (HeadKind kind : {HeadKind::Latte, HeadKind::MlpFilm}) {
    HeadFile head = small_head(kind, 5);
    head.config.trigger = {0.6f, 0.2f, 3};
    head.config.backbone_llm = "llm.gguf";
    const std::string path = write_head(head, std::string("roundtrip-") + kind_name(kind));
    const HeadFile back = read_head_file(path);
    EXPECT_EQ(back.weights.tensors, head.weights.tensors);
    EXPECT_EQ(back.config.trigger.min_steps, 3);
    EXPECT_EQ(back.config.kind, kind);
    const std::string text = describe_head_file(path);
    EXPECT_NE(text.find(kind_name(kind)), std::string::npos) << text;
    EXPECT_NE(text.find("threshold 0.6"), std::string::npos) << text;
    const auto loaded = StopHead::load(path);
    EXPECT_EQ(loaded->kind(), kind_name(kind));
    EXPECT_EQ(loaded->trigger().margin, 0.2f);
  }
}

TEST(StopHead, BadFilesGetAnErrorNamingTheFileAndField) {
  const auto error_of = [](const std::string& path) {
    try {
      read_head_file(path);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("(no error)");
  };
  const HeadFile good = small_head(HeadKind::Latte, 9);
  const std::string path = write_head(good, "good");

  HeadFile nan = good;
  nan.weights.tensors[3][2] = std::nanf("");
  const std::string nan_path = test::scratch_dir("stop-head") + "/nan.gguf";
  EXPECT_THROW(write_head_file(nan_path, nan), Error);
  EXPECT_FALSE(std::filesystem::exists(nan_path));  // nothing half-written

  // A weight turned NaN on disk.
  const std::string corrupt = test::scratch_dir("stop-head") + "/corrupt.gguf";
  std::filesystem::copy_file(path, corrupt, std::filesystem::copy_options::overwrite_existing);
  {
    const model::GgufFile file(corrupt);
    const model::TensorInfo* t = file.find_tensor("latte.out.weight");
    ASSERT_NE(t, nullptr);
    std::fstream f(corrupt, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(static_cast<std::streamoff>(t->offset));
    const float bad = std::nanf("");
    f.write(reinterpret_cast<const char*>(&bad), sizeof(bad));
  }
  EXPECT_NE(error_of(corrupt).find("latte.out.weight"), std::string::npos) << error_of(corrupt);

  // Truncated.
  const std::string truncated = test::scratch_dir("stop-head") + "/truncated.gguf";
  std::filesystem::copy_file(path, truncated, std::filesystem::copy_options::overwrite_existing);
  std::filesystem::resize_file(truncated, std::filesystem::file_size(path) - 100);
  EXPECT_NE(error_of(truncated).find("truncated"), std::string::npos) << error_of(truncated);

  // Fields the code cannot run.
  HeadConfig c = good.config;
  c.latte.heads = 5;  // does not divide 32
  EXPECT_THROW(validate_head_config(c, "x"), Error);
  c = good.config;
  c.trigger.threshold = 1.5f;
  try {
    validate_head_config(c, "head.gguf");
    FAIL() << "a threshold of 1.5 was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("head.gguf: trigger.threshold"), std::string::npos)
        << e.what();
  }
  c = good.config;
  c.vision_width = 7;  // LATTE reads no vision features
  EXPECT_THROW(validate_head_config(c, "x"), Error);
  // A backbone file is not a head.
  const auto backbone = test::tiny_backbone();
  EXPECT_NE(error_of(backbone.llm_path).find("general.architecture"), std::string::npos);
}

// The MLP kinds: the training graph's ranks are the inference code's, decision by decision.
TEST(StopHead, TrainingForwardEqualsInference) {
  for (HeadKind kind : kMlpKinds) {
    const HeadFile head = small_head(kind, 11);
    const std::string path = write_head(head, std::string("forward-") + kind_name(kind));
    const HeadConfig& c = head.config;
    const HeadEpisode e = random_episode(c, 40, 3);
    const auto loaded = StopHead::load(path);
    auto episode = loaded->begin_episode();
    std::vector<float> inference;
    const auto groups = input_groups(c);
    for (int k = 0; k < e.decisions; ++k) {
      StopHeadInputs in;
      for (size_t g = 0; g < groups.size(); ++g) {
        const float* row = e.groups[g].data() + static_cast<size_t>(k) * group_width(c, groups[g]);
        if (groups[g] == InputGroup::Hidden) in.hidden = row;
        if (groups[g] == InputGroup::Vision) in.vision = row;
        if (groups[g] == InputGroup::Instruction) in.instruction = row;
      }
      inference.push_back(episode->rank(in));
    }
    HeadComputer computer(c, head.weights, e.decisions, 1);
    std::vector<RowRef> rows;
    for (int k = 0; k < e.decisions; ++k) rows.push_back({0, k});
    std::vector<float> graph;
    computer.compute(decision_batch(c, head.weights, {e}, rows, e.decisions, 1.0f), &graph,
                     nullptr);
    const double diff = max_abs_difference(inference, graph);
    std::printf("%-11s training graph vs inference: max |difference| %.3g\n", kind_name(kind),
                diff);
    EXPECT_LT(diff, 1e-5) << kind_name(kind);
  }
}

// LATTE ranks one decision at a time from its cached keys and values; the training graph
// computes the whole episode at once with the banded causal mask. 300 decisions wrap a
// 256-decision buffer (positions past the last learned one reuse it).
TEST(Latte, IncrementalRanksEqualAFullRecomputeAcrossTheBufferWrap) {
  HeadConfig c = default_head_config(HeadKind::Latte, 64, 0, 3);  // the paper's shape, 64 wide
  HeadFile head{c, initial_weights(c, 21)};
  uint64_t state = 99;
  const auto specs = head_parameters(c);
  for (size_t i = 0; i < specs.size(); ++i)
    for (float& v : head.weights.tensors[i]) {
      if (specs[i].name.find(".scale") != std::string::npos) v = uniform(&state, 0.5f, 2.0f);
      if (specs[i].init != ParameterSpec::Init::Matrix && specs[i].trainable)
        v += uniform(&state, -0.2f, 0.2f);
      if (specs[i].name == "latte.pos") v *= 25.0f;  // positions that matter
    }
  const std::string path = write_head(head, "latte-wrap");
  const int decisions = 300;
  std::vector<std::vector<float>> raw(decisions, std::vector<float>(64));
  for (auto& row : raw)
    for (float& v : row) v = uniform(&state, -1.0f, 1.0f);

  const auto loaded = StopHead::load(path);
  auto episode = loaded->begin_episode();
  std::vector<float> incremental;
  for (const auto& row : raw) {
    StopHeadInputs in;
    in.hidden = row.data();
    incremental.push_back(episode->rank(in));
  }
  // The graph reads the causal moving average as head_episodes() prepares it.
  HeadEpisode e;
  e.decisions = decisions;
  e.targets.assign(decisions, 0.0f);
  std::vector<float> averaged(static_cast<size_t>(decisions) * 64);
  for (int t = 0; t < decisions; ++t) {
    const int n = std::min(t + 1, c.latte.average);
    std::vector<const float*> history;
    for (int j = t - n + 1; j <= t; ++j) history.push_back(raw[static_cast<size_t>(j)].data());
    mean_of_rows(history.data(), n, 64, averaged.data() + static_cast<size_t>(t) * 64);
  }
  e.groups.push_back(averaged);
  HeadComputer computer(c, head.weights, decisions, 1);
  std::vector<float> full;
  computer.compute(sequence_batch(c, head.weights, {e}, {0}, decisions, 1.0f), &full, nullptr);
  full.resize(decisions);
  const double diff = max_abs_difference(incremental, full);
  double spread = 0;
  for (float r : incremental) spread = std::max(spread, std::fabs(double(r) - incremental[0]));
  std::printf(
      "LATTE incremental vs full recompute over %d decisions: max |difference| %.3g "
      "(ranks spread %.3g)\n",
      decisions, diff, spread);
  EXPECT_LT(diff, 1e-5);
  EXPECT_GT(spread, 1e-2);  // the ranks are not all the same: the comparison means something
  // A second episode starts from an empty buffer again.
  auto again = loaded->begin_episode();
  StopHeadInputs in;
  in.hidden = raw[0].data();
  EXPECT_EQ(again->rank(in), incremental[0]);
}

// ggml's backward of every kind's graph (both losses) against central finite differences.
TEST(StopHead, BackwardMatchesFiniteDifferences) {
  for (HeadKind kind : {HeadKind::MlpVision, HeadKind::MlpConcat, HeadKind::MlpFilm,
                        HeadKind::MlpHidden, HeadKind::Latte}) {
    const HeadFile head = small_head(kind, 13);
    const HeadConfig& c = head.config;
    std::vector<HeadEpisode> episodes = {random_episode(c, 7, 1), random_episode(c, 5, 2)};
    const int rows = 16;
    HeadBatch batch;
    if (kind == HeadKind::Latte) {
      batch = sequence_batch(c, head.weights, episodes, {0, 1}, rows, 1.0f / 12);
    } else {
      std::vector<RowRef> refs;
      for (size_t e = 0; e < episodes.size(); ++e)
        for (int k = 0; k < episodes[e].decisions; ++k) refs.push_back({e, k});
      batch = decision_batch(c, head.weights, episodes, refs, rows, 1.0f / 12);
    }
    HeadComputer computer(c, head.weights, rows, 1);
    train::AdamW optimizer(computer.parameters().trainable(), {});
    computer.compute(batch, nullptr, &optimizer);
    int checked = 0;
    for (ggml_tensor* t : computer.parameters().trainable()) {
      const std::vector<float>& grad = optimizer.state_of(t).grad;
      size_t best = 0;
      for (size_t i = 1; i < grad.size(); ++i)
        if (std::fabs(grad[i]) > std::fabs(grad[best])) best = i;
      if (std::fabs(grad[best]) < 1e-4) continue;  // e.g. a tensor behind a dead ReLU
      float* w = static_cast<float*>(t->data) + best;
      const float original = *w;
      // Small steps: a larger one moves ReLU kinks across rows.
      const float h = 2e-3f * std::max(1.0f, std::fabs(original));
      *w = original + h;
      const double up = computer.compute(batch, nullptr, nullptr);
      *w = original - h;
      const double down = computer.compute(batch, nullptr, nullptr);
      *w = original;
      const double numeric = (up - down) / (2.0 * double(h));
      EXPECT_NEAR(grad[best], numeric, 3e-2 * std::fabs(numeric) + 5e-5)
          << kind_name(kind) << " " << t->name;
      ++checked;
    }
    std::printf("%-11s %d of %zu tensors checked against finite differences\n", kind_name(kind),
                checked, computer.parameters().trainable().size());
    EXPECT_GE(checked * 10, static_cast<int>(computer.parameters().trainable().size()) * 8);
  }
}

// Training drives the loss of a small fixed set far down: the graph, its gradients and the
// optimizer work together.
TEST(StopHead, TrainingOverfitsASmallSet) {
  for (HeadKind kind : {HeadKind::MlpHidden, HeadKind::Latte}) {
    HeadFile head = small_head(kind, 17);
    const HeadConfig& c = head.config;
    std::vector<HeadEpisode> episodes;
    for (int e = 0; e < 4; ++e) episodes.push_back(random_episode(c, 12, 40 + e));
    fit_standardisation(c, episodes, head.weights);
    const int rows = 48;
    HeadComputer computer(c, head.weights, rows, 1);
    train::AdamW optimizer(computer.parameters().trainable(), {3e-3f, 0.9f, 0.999f, 1e-8f, 0, 0});
    std::vector<RowRef> refs;
    for (size_t e = 0; e < episodes.size(); ++e)
      for (int k = 0; k < episodes[e].decisions; ++k) refs.push_back({e, k});
    const HeadBatch batch =
        kind == HeadKind::Latte
            ? sequence_batch(c, head.weights, episodes, {0, 1, 2, 3}, rows, 1.0f / 48)
            : decision_batch(c, head.weights, episodes, refs, rows, 1.0f / 48);
    const double first = computer.compute(batch, nullptr, nullptr);
    double last = first;
    for (int step = 0; step < 400; ++step) {
      last = computer.compute(batch, nullptr, &optimizer);
      optimizer.step(1);
    }
    last = computer.compute(batch, nullptr, nullptr);
    std::printf("%-11s overfit: loss %.5f -> %.6f\n", kind_name(kind), first, last);
    EXPECT_LT(last, 0.02 * first) << kind_name(kind);
  }
}

TEST(StopTrigger, FiresOnceAPeakHasTurnedOver) {
  const auto fires_at = [](const StopTrigger& t, const std::vector<float>& ranks) {
    TriggerState s(t);
    for (size_t k = 0; k < ranks.size(); ++k)
      if (s.update(ranks[k])) return static_cast<int>(k);
    return -1;
  };
  const StopTrigger t{0.5f, 0.15f, 0};
  EXPECT_EQ(fires_at(t, {0.1f, 0.4f, 0.7f, 0.6f, 0.5f, 0.3f}), 4);  // 0.5 <= 0.7 - 0.15
  EXPECT_EQ(fires_at(t, {0.1f, 0.45f, 0.2f, 0.1f}), -1);            // never above the threshold
  EXPECT_EQ(fires_at(t, {0.9f, 0.8f, 0.95f, 0.85f, 0.79f}), 4);     // the running maximum moved
  EXPECT_EQ(fires_at({0.5f, 0.15f, 5}, {0.9f, 0.1f, 0.1f, 0.1f, 0.1f, 0.1f}), 4);  // min_steps
  EXPECT_EQ(fires_at({0.5f, 0.0f, 0}, {0.6f}), 0);  // no margin: fires at the first rank above
}
