// The training sequences are what the driver feeds the LLM: a driver rollout in the simulator,
// recorded through a LanguageModel that logs every position it is given, matches the sequences
// rebuilt from the recorded episode token for token and row for row.
#include <edgevln/edgevln.h>
#include <gtest/gtest.h>

#include <algorithm>

#include "eval/evaluator.h"
#include "test-support.h"
#include "train/rollout-recorder.h"
#include "train/train-fixtures.h"
#include "train/window-sequences.h"

using namespace edgevln;

namespace {

// The real model, with a log of the context: per position a token id or -1 plus its row.
// Each window's context is kept when the driver empties the cache for the next one.
class LoggingLanguageModel final : public LanguageModel {
 public:
  explicit LoggingLanguageModel(std::unique_ptr<LanguageModel> model) : m_(std::move(model)) {}

  std::vector<train::TrainingSequence> windows() const {
    auto all = finished_;
    if (!current_.tokens.empty()) all.push_back(current_);
    return all;
  }

  int embedding_dim() const override { return m_->embedding_dim(); }
  int layer_count() const override { return m_->layer_count(); }
  int context_size() const override { return m_->context_size(); }
  const std::vector<int>& tap_layers() const override { return m_->tap_layers(); }
  std::vector<int32_t> tokenize(const std::string& t) const override { return m_->tokenize(t); }
  std::vector<float> embed_tokens(const std::vector<int32_t>& t) const override {
    return m_->embed_tokens(t);
  }
  std::string detokenize(const std::vector<int32_t>& t) const override { return m_->detokenize(t); }
  // One sequence: the log follows sequence 0, the only one the faithful and fast drivers use.
  int batch_size() const override { return m_->batch_size(); }
  int sequence_count() const override { return 1; }
  void use_sequence(int sequence) override { m_->use_sequence(sequence); }
  int sequence() const override { return m_->sequence(); }
  int position() const override { return m_->position(); }
  void truncate(int position) override {
    if (position == 0 && !current_.tokens.empty()) finished_.push_back(current_);
    cut(position);
    m_->truncate(position);
  }
  PrefillResult append(const std::vector<Segment>& segments, LogitRows rows) override {
    auto result = m_->append(segments, rows);
    const size_t dim = static_cast<size_t>(embedding_dim());
    for (const Segment& s : segments) {
      if (s.is_text()) {
        const auto ids = s.tokens.empty() ? tokenize(s.text) : s.tokens;
        current_.tokens.insert(current_.tokens.end(), ids.begin(), ids.end());
      } else {
        current_.tokens.insert(current_.tokens.end(), s.embeddings.size() / dim, -1);
        current_.image_rows.insert(current_.image_rows.end(), s.embeddings.begin(),
                                   s.embeddings.end());
      }
    }
    return result;
  }
  PrefillResult append_tokens(const std::vector<int32_t>& tokens) override {
    current_.tokens.insert(current_.tokens.end(), tokens.begin(), tokens.end());
    return m_->append_tokens(tokens);
  }
  Generation generate(int, const std::vector<int32_t>&) override {
    throw Error("the driver decodes through append_tokens");
  }
  int32_t greedy_token() const override { return m_->greedy_token(); }
  std::vector<float> logits() const override { return m_->logits(); }
  int logit_row_count() const override { return m_->logit_row_count(); }
  const float* logit_row(int index) const override { return m_->logit_row(index); }
  int vocab_size() const override { return m_->vocab_size(); }
  void restrict_logits(const std::vector<int32_t>& tokens) override { m_->restrict_logits(tokens); }
  void set_interrupt(std::function<bool()> interrupted) override {
    m_->set_interrupt(std::move(interrupted));
  }
  std::vector<uint8_t> save_context() const override { return m_->save_context(); }
  void restore_context(const std::vector<uint8_t>& state) override { m_->restore_context(state); }

 private:
  void cut(int position) {
    const size_t dim = static_cast<size_t>(embedding_dim());
    size_t rows = 0;
    for (int p = 0; p < position; ++p) rows += current_.tokens[static_cast<size_t>(p)] < 0;
    current_.tokens.resize(static_cast<size_t>(position));
    current_.image_rows.resize(rows * dim);
  }

  std::unique_ptr<LanguageModel> m_;
  train::TrainingSequence current_;
  std::vector<train::TrainingSequence> finished_;
};

struct Rollout {
  eval::Episode episode;
  eval::EvalOptions options;
};

// A val_unseen episode long enough for three windows, rendered small.
Rollout long_episode() {
  const auto set = test::generated_episodes("val_unseen", 40, 3);
  Rollout r;
  r.episode = set.episodes.front();
  for (const auto& e : set.episodes)
    if (e.geodesic_distance > r.episode.geodesic_distance) r.episode = e;
  r.options.camera.width = 64;
  r.options.camera.height = 48;
  r.options.progress = false;
  r.options.max_steps = 100;
  return r;
}

DriverOptions trained_model_options() {
  DriverOptions o;
  o.strategy = DriverOptions::Strategy::Faithful;
  o.constrain_to_actions = true;
  o.min_chunk_actions = o.max_chunk_actions = 4;
  return o;
}

}  // namespace

TEST(WindowSequences, EqualWhatTheDriverFeedsTheModel) {
  const auto files = test::tiny_backbone();
  auto vision = VisionEncoder::load(files.vision_path);
  LoggingLanguageModel llm(LanguageModel::load(files.llm_path, LanguageModel::Options{}));
  const DriverOptions options = trained_model_options();
  auto driver = Driver::create(*vision, llm, options);
  train::RolloutRecorder recorder(*vision, driver.get(), options);

  const Rollout r = long_episode();
  eval::run_episode(r.episode, {}, recorder, r.options);
  const train::RecordedEpisode recorded = recorder.finish();
  ASSERT_GT(recorded.steps.size(), 64u) << "the random model stopped before the third window";

  train::WindowSequenceBuilder builder(llm, options, vision->tokens_per_frame());
  const auto built = builder.build(recorded);
  const auto fed = llm.windows();
  ASSERT_EQ(built.size(), fed.size());
  for (size_t w = 0; w < built.size(); ++w) {
    EXPECT_EQ(built[w].tokens, fed[w].tokens) << "window " << w;
    EXPECT_EQ(built[w].image_rows, fed[w].image_rows) << "window " << w;
    ASSERT_EQ(built[w].labels.size(), built[w].label_positions.size());
    EXPECT_GE(built[w].labels.size(), 5u);
  }
  // Labels are the expert's action at each state the driver's chunk led to.
  size_t labelled = 0;
  const auto candidates = builder.candidate_tokens();
  for (const auto& seq : built)
    for (size_t i = 0; i < seq.labels.size(); ++i) {
      EXPECT_NE(std::find(candidates.begin(), candidates.end(), seq.labels[i]), candidates.end());
      ++labelled;
    }
  EXPECT_GE(labelled, recorded.steps.size());  // one per step, plus the chunk ends

  // A frame turn (the auxiliary tasks' single frame) is the driver's later turn for that frame:
  // the tokens and rows it fed between the first chunk's <|im_end|> and the second answer.
  ASSERT_TRUE(recorded.steps[4].call) << "chunks are 4 actions";
  const auto turn = builder.frame_turn(recorded.steps[4].embedding, Action::TurnLeft);
  EXPECT_EQ(turn.labels, std::vector<int32_t>{builder.action_token(Action::TurnLeft)});
  ASSERT_EQ(turn.label_positions, std::vector<int>{static_cast<int>(turn.tokens.size()) - 1});
  ASSERT_GT(built[0].label_positions.size(), 5u);
  const int answer = built[0].label_positions[5];  // after 4 actions and <|im_end|>
  const int turn_length = static_cast<int>(turn.tokens.size());
  ASSERT_GE(answer + 1, turn_length);
  const std::vector<int32_t> fed_turn(fed[0].tokens.begin() + (answer + 1 - turn_length),
                                      fed[0].tokens.begin() + (answer + 1));
  EXPECT_EQ(fed_turn, turn.tokens);
  const auto rows_before =
      std::count(fed[0].tokens.begin(), fed[0].tokens.begin() + (answer + 1), -1);
  const auto end = static_cast<std::ptrdiff_t>(rows_before) * llm.embedding_dim();
  const auto length = static_cast<std::ptrdiff_t>(turn.image_rows.size());
  ASSERT_GE(end, length);
  const std::vector<float> fed_rows(fed[0].image_rows.begin() + (end - length),
                                    fed[0].image_rows.begin() + end);
  EXPECT_EQ(fed_rows, turn.image_rows);
}

TEST(WindowSequences, ExpertRolloutTeachesItsOwnChunks) {
  const auto files = test::tiny_backbone();
  auto vision = VisionEncoder::load(files.vision_path);
  auto llm = LanguageModel::load(files.llm_path, LanguageModel::Options{});
  train::RolloutRecorder recorder(*vision, nullptr, trained_model_options());
  Rollout r = long_episode();
  r.options.max_steps = 500;
  const auto run = eval::run_episode(r.episode, {}, recorder, r.options);
  EXPECT_TRUE(run.result.success);
  const auto recorded = recorder.finish();

  const train::WindowSequenceBuilder builder(*llm, trained_model_options(),
                                             vision->tokens_per_frame());
  const auto seqs = builder.build(recorded);
  EXPECT_EQ(seqs.size(), (recorded.steps.size() + 31) / 32);
  size_t labels = 0;
  for (const auto& seq : seqs)
    for (size_t i = 0; i < seq.labels.size(); ++i, ++labels) {
      const size_t next = static_cast<size_t>(seq.label_positions[i]) + 1;
      ASSERT_LE(next, seq.tokens.size());
      if (next < seq.tokens.size()) {
        EXPECT_EQ(seq.tokens[next], seq.labels[i]);
      }
    }
  EXPECT_EQ(labels, recorded.steps.size() + recorded.steps.size() / 4);
  EXPECT_EQ(seqs.back().labels.back(), builder.action_token(Action::Stop));

  // Keyframes, read off the tokens alone: an action label that differs from the last answer
  // token before it in the window, or that has none before it (the first turn's prompt names
  // the actions, so answers start after the first label's position).
  auto actions = builder.candidate_tokens();
  actions.pop_back();  // <|im_end|>
  auto is_action = [&](int32_t t) {
    return std::find(actions.begin(), actions.end(), t) != actions.end();
  };
  size_t keyframes = 0;
  for (const auto& seq : seqs) {
    ASSERT_EQ(seq.keyframes.size(), seq.labels.size());
    for (size_t i = 0; i < seq.labels.size(); ++i) {
      int32_t before = -1;
      for (int p = seq.label_positions[i]; p > seq.label_positions[0] && before < 0; --p)
        if (is_action(seq.tokens[static_cast<size_t>(p)]))
          before = seq.tokens[static_cast<size_t>(p)];
      const bool expected = is_action(seq.labels[i]) && seq.labels[i] != before;
      EXPECT_EQ(seq.keyframes[i] == 1, expected) << "label " << i;
      keyframes += seq.keyframes[i];
    }
  }
  EXPECT_GT(keyframes, seqs.size());  // more than the windows' first actions: the route turns
  EXPECT_LT(keyframes * 2, labels);
}

TEST(WindowSequences, ExpertNoiseActsAgainstItsLabelsAndStillArrives) {
  const auto files = test::tiny_backbone();
  auto vision = VisionEncoder::load(files.vision_path);
  auto llm = LanguageModel::load(files.llm_path, LanguageModel::Options{});
  const DriverOptions options = trained_model_options();
  const train::WindowSequenceBuilder builder(*llm, options, vision->tokens_per_frame());
  const auto set = test::generated_episodes("val_unseen", 6, 11);
  eval::EvalOptions run_options = long_episode().options;
  run_options.max_steps = 500;
  auto record = [&](double noise, uint64_t seed) {
    train::ExpertOptions expert;
    expert.noise = noise;
    expert.seed = seed;
    train::RolloutRecorder recorder(*vision, nullptr, options, expert);
    std::vector<train::RecordedEpisode> episodes;
    int successes = 0;
    for (const auto& e : set.episodes) {
      successes += eval::run_episode(e, {}, recorder, run_options).result.success ? 1 : 0;
      episodes.push_back(recorder.finish());
    }
    return std::make_pair(episodes, successes);
  };
  auto taken = [](const std::vector<train::RecordedEpisode>& episodes) {
    std::vector<Action> all;
    for (const auto& e : episodes)
      for (const auto& s : e.steps) all.push_back(s.taken);
    return all;
  };

  const auto [clean, clean_successes] = record(0.0, 7);
  for (const auto& e : clean) {
    EXPECT_EQ(e.noisy_steps, 0);
    for (const auto& s : e.steps) EXPECT_EQ(s.taken, s.expert);
  }
  const auto [noisy, noisy_successes] = record(0.3, 7);
  EXPECT_EQ(noisy_successes, clean_successes) << "the expert recovers from its noise";
  EXPECT_EQ(taken(record(0.3, 7).first), taken(noisy)) << "seeded";
  EXPECT_NE(taken(record(0.3, 8).first), taken(noisy));

  size_t steps = 0, against = 0, clean_steps = 0;
  for (const auto& e : clean) clean_steps += e.steps.size();
  for (const auto& e : noisy) {
    int count = 0;
    for (const auto& s : e.steps) {
      EXPECT_TRUE(s.by_expert);
      if (s.taken == s.expert) continue;
      EXPECT_NE(s.taken, Action::Stop) << "noise never ends an episode";
      ++count;
    }
    EXPECT_EQ(e.noisy_steps, count);
    steps += e.steps.size();
    against += static_cast<size_t>(count);

    // In the windows the context holds what was done and the label what the expert wanted.
    size_t differing = 0;
    for (const auto& seq : builder.build(e))
      for (size_t i = 0; i < seq.labels.size(); ++i) {
        const size_t next = static_cast<size_t>(seq.label_positions[i]) + 1;
        if (next < seq.tokens.size() && seq.tokens[next] != seq.labels[i]) ++differing;
      }
    EXPECT_EQ(differing, static_cast<size_t>(count)) << "episode " << e.episode_id;
  }
  EXPECT_GT(against * 10, steps * 2) << against << " of " << steps;
  EXPECT_LT(against * 10, steps * 4) << against << " of " << steps;
  EXPECT_GT(steps, clean_steps) << "corrections take steps";

  train::ExpertOptions bad;
  for (double noise : {-0.1, 1.0}) {
    bad.noise = noise;
    EXPECT_THROW(train::RolloutRecorder(*vision, nullptr, options, bad), Error) << noise;
  }
}

TEST(WindowSequences, TheExpertTakesOverAtAWindowBoundaryAndReachesTheGoal) {
  const auto files = test::tiny_backbone();
  auto vision = VisionEncoder::load(files.vision_path);
  auto llm = LanguageModel::load(files.llm_path, LanguageModel::Options{});
  const DriverOptions options = trained_model_options();
  auto driver = Driver::create(*vision, *llm, options);
  Rollout r = long_episode();
  r.options.max_steps = 500;

  train::RolloutRecorder never(*vision, driver.get(), options, {0.0, 1, {}});
  eval::run_episode(r.episode, {}, never, r.options);
  const auto alone = never.finish();
  EXPECT_EQ(alone.takeover_step, -1);
  ASSERT_GT(alone.steps.size(), 32u) << "the random model stopped inside the first window";
  for (const auto& s : alone.steps) EXPECT_FALSE(s.by_expert);

  train::RolloutRecorder always(*vision, driver.get(), options, {1.0, 1, {}});
  const auto run = eval::run_episode(r.episode, {}, always, r.options);
  const auto mixed = always.finish();
  ASSERT_EQ(mixed.takeover_step, 32);  // the first boundary after the first window
  EXPECT_TRUE(run.result.success) << "the expert finishes from where the driver left it";
  for (size_t t = 0; t < mixed.steps.size(); ++t) {
    const auto& s = mixed.steps[t];
    EXPECT_EQ(s.by_expert, t >= 32) << "step " << t;
    if (t < 32) {
      EXPECT_EQ(s.taken, alone.steps[t].taken) << "the driver acts alone until the takeover";
    } else {
      EXPECT_EQ(s.taken, s.expert) << "step " << t;
      EXPECT_EQ(s.call, (t - 32) % 4 == 0) << "step " << t;
    }
  }

  // The expert's windows teach its own chunks and end on STOP.
  const train::WindowSequenceBuilder builder(*llm, options, vision->tokens_per_frame());
  const auto seqs = builder.build(mixed);
  ASSERT_EQ(seqs.size(), (mixed.steps.size() + 31) / 32);
  for (size_t w = 1; w < seqs.size(); ++w)
    for (size_t i = 0; i < seqs[w].labels.size(); ++i) {
      const size_t next = static_cast<size_t>(seqs[w].label_positions[i]) + 1;
      if (next < seqs[w].tokens.size()) {
        EXPECT_EQ(seqs[w].tokens[next], seqs[w].labels[i]);
      }
    }
  EXPECT_EQ(seqs.back().labels.back(), builder.action_token(Action::Stop));

  EXPECT_THROW(train::RolloutRecorder(*vision, driver.get(), options, {1.5, 1, {}}), Error);
}
