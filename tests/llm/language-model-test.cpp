#include <edgevln/edgevln.h>
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <limits>

#include "driver/streamvln-prompt.h"
#include "model/gguf-file.h"
#include "model/inspect.h"
#include "quant/quantize.h"
#include "test-support.h"

using namespace edgevln;

namespace {

std::unique_ptr<LanguageModel> tiny_llm(int tap_layer = -1, int context = 1024) {
  LanguageModel::Options options;
  options.context = context;
  if (tap_layer != -1) options.tap_layers = {tap_layer};
  return LanguageModel::load(test::tiny_backbone().llm_path, options);
}

std::vector<float> frame_rows(int rows, float phase) {
  std::vector<float> v(static_cast<size_t>(rows) * 256);
  for (size_t i = 0; i < v.size(); ++i) v[i] = 0.01f * static_cast<float>((i * 37) % 101) - phase;
  return v;
}

}  // namespace

TEST(LanguageModel, TokenizerHoldsStreamVlnActionTokens) {
  auto llm = tiny_llm();
  for (const auto& token : model::streamvln_action_tokens()) {
    const auto ids = llm->tokenize(token.text);
    ASSERT_EQ(ids.size(), 1u) << token.text;
    EXPECT_EQ(ids[0], token.id) << token.text;
    EXPECT_EQ(llm->detokenize(ids), token.text);
  }
  EXPECT_EQ(llm->tokenize("<|im_start|>user\n").front(), 151644);
}

TEST(LanguageModel, GreedyGenerationIsDeterministicAndTruncationRestoresState) {
  auto llm = tiny_llm();
  const auto prompt = driver::first_turn("Go to the kitchen.", {}, frame_rows(16, 0.2f), false);
  llm->append(prompt);
  const int after_prompt = llm->position();
  const auto logits = llm->logits();
  const auto first = llm->generate(6, {151645});
  EXPECT_EQ(first.tokens.size(), 6u);
  EXPECT_EQ(first.decode_steps, 6);
  EXPECT_EQ(llm->position(), after_prompt + 6);

  // Dropping the generated positions and the last prompt position, then re-appending the
  // latter, must reproduce the same logits and the same continuation.
  llm->truncate(after_prompt - 1);
  const auto last_prompt_token = llm->tokenize(prompt.back().text).back();
  llm->append_tokens({last_prompt_token});
  const auto again_logits = llm->logits();
  // One position alone or in the prompt's batch: the F16 products split their sums differently.
  const double tolerance = 1e-3 * test::f16_product_error_scale();
  for (size_t i = 0; i < logits.size(); i += 997)
    EXPECT_NEAR(again_logits[i], logits[i], tolerance);
  EXPECT_EQ(llm->generate(6, {151645}).tokens, first.tokens);

  llm->truncate(0);
  EXPECT_EQ(llm->position(), 0);
  EXPECT_THROW(llm->greedy_token(), Error);
}

// A saved context put back after another prompt used the cache continues exactly as if
// nothing had happened in between (edgevln serve parks sessions this way).
TEST(LanguageModel, SavedContextRestoresExactly) {
  auto llm = tiny_llm();
  llm->append(driver::first_turn("Go to the kitchen.", {}, frame_rows(16, 0.2f), false));
  const int position = llm->position();
  const auto saved = llm->save_context();
  const auto expected = llm->generate(6, {151645}).tokens;
  const auto expected_logits = llm->logits();

  llm->truncate(0);
  llm->append(driver::first_turn("Leave the house.", {}, frame_rows(16, 0.7f), false));
  llm->restore_context(saved);
  EXPECT_EQ(llm->position(), position);
  EXPECT_THROW(llm->greedy_token(), Error) << "logits are not part of the context";
  // The last prompt token is in the cache; re-decoding the first generated token from the
  // restored cache must give the same continuation bit for bit.
  llm->append_tokens({expected[0]});
  const auto rest = llm->generate(5, {151645}).tokens;
  EXPECT_EQ(rest, std::vector<int32_t>(expected.begin() + 1, expected.end()));
  EXPECT_EQ(llm->logits(), expected_logits);

  llm->restore_context({});
  EXPECT_EQ(llm->position(), 0);
  EXPECT_THROW(llm->restore_context({1, 2, 3, 4, 5, 6}), Error);
  EXPECT_EQ(llm->position(), 0);
}

// A second sequence is a cache of its own: whatever it holds, and whenever it was filled, the
// first computes bit for bit what a one-sequence model computes, and both survive a save.
TEST(LanguageModel, SequencesAreIndependentCaches) {
  const auto files = test::tiny_backbone();
  LanguageModel::Options options;
  options.context = 1024;
  options.tap_layers = {3};
  auto single = LanguageModel::load(files.llm_path, options);
  options.sequences = 2;
  auto pair = LanguageModel::load(files.llm_path, options);
  EXPECT_EQ(single->sequence_count(), 1);
  EXPECT_EQ(pair->sequence_count(), 2);
  EXPECT_EQ(pair->context_size(), 1024) << "each sequence has the whole context";

  const auto turn =
      driver::first_turn("Go to the kitchen.", {frame_rows(16, 0.1f)}, frame_rows(16, 0.3f), true);
  const auto other =
      driver::first_turn("Leave the house.", {frame_rows(16, 0.6f)}, frame_rows(16, 0.9f), false);
  const auto expected = single->append(turn, LogitRows{4, 0});
  std::vector<std::vector<float>> expected_rows;
  for (int r = 0; r < single->logit_row_count(); ++r)
    expected_rows.emplace_back(single->logit_row(r), single->logit_row(r) + single->vocab_size());
  const auto expected_tokens = single->generate(5, {}).tokens;

  // Sequence 1 is filled first, then again between the turn and its continuation.
  pair->use_sequence(1);
  pair->append(other);
  const int other_position = pair->position();
  pair->use_sequence(0);
  EXPECT_EQ(pair->position(), 0);
  const auto actual = pair->append(turn, LogitRows{4, 0});
  EXPECT_EQ(actual.tapped, expected.tapped);
  ASSERT_EQ(pair->logit_row_count(), 4);
  for (int r = 0; r < 4; ++r)
    EXPECT_EQ(std::vector<float>(pair->logit_row(r), pair->logit_row(r) + pair->vocab_size()),
              expected_rows[static_cast<size_t>(r)])
        << "row " << r;
  pair->use_sequence(1);
  pair->append_tokens({198, 198});
  pair->truncate(other_position);
  pair->use_sequence(0);
  pair->append_tokens({expected_tokens[0]});
  pair->truncate(pair->position() - 1);
  pair->append_tokens({expected_tokens[0]});
  std::vector<int32_t> continued = {expected_tokens[0]};
  const auto rest = pair->generate(4, {}).tokens;
  continued.insert(continued.end(), rest.begin(), rest.end());
  EXPECT_EQ(continued, expected_tokens);

  // Emptying one sequence leaves the other; a saved context holds both.
  const auto saved = pair->save_context();
  const int position = pair->position();
  pair->use_sequence(1);
  pair->truncate(0);
  EXPECT_EQ(pair->position(), 0);
  pair->use_sequence(0);
  EXPECT_EQ(pair->position(), position);
  pair->restore_context(saved);
  EXPECT_EQ(pair->position(), position);
  pair->use_sequence(1);
  EXPECT_EQ(pair->position(), other_position);
  pair->append_tokens({198});  // the restored sequence 1 decodes as the unsaved one did
  const auto after_restore = pair->logits();
  pair->truncate(0);
  pair->append(other);
  pair->append_tokens({198});
  EXPECT_EQ(pair->logits(), after_restore);

  // Sequence 1 computes what sequence 0 computes.
  pair->truncate(0);
  const auto on_one = pair->append(turn, LogitRows{4, 0});
  EXPECT_EQ(on_one.tapped, expected.tapped);
  for (int r = 0; r < 4; ++r)
    EXPECT_EQ(std::vector<float>(pair->logit_row(r), pair->logit_row(r) + pair->vocab_size()),
              expected_rows[static_cast<size_t>(r)])
        << "sequence 1, row " << r;

  EXPECT_THROW(pair->use_sequence(2), Error);
  EXPECT_THROW(pair->use_sequence(-1), Error);
  EXPECT_THROW(single->restore_context(saved), Error) << "two sequences into one";
  options.sequences = 0;
  EXPECT_THROW(LanguageModel::load(files.llm_path, options), Error);
}

// An interrupted append leaves the sequence as it was, even in its second forward pass, and
// the same append afterwards computes what it computes uninterrupted.
TEST(LanguageModel, AnInterruptedAppendLeavesTheSequenceAsItWas) {
  const auto files = test::tiny_backbone();
  LanguageModel::Options options;
  options.context = 1024;
  options.batch = 16;
  auto llm = LanguageModel::load(files.llm_path, options);
  EXPECT_EQ(llm->batch_size(), 16);
  const auto prompt = driver::first_turn("Go to the kitchen.", {}, frame_rows(16, 0.2f), false);
  llm->append_tokens({198, 198, 198});
  const int start = llm->position();
  std::atomic<int> asked{0};
  llm->set_interrupt([&] { return ++asked < 0; });  // never, but counts the questions
  llm->append_tokens(std::vector<int32_t>(16, 198));
  const int per_pass = asked.load();
  ASSERT_GT(per_pass, 0) << "the graph asks between its operations";
  llm->truncate(start);
  llm->append(prompt);
  const auto expected = llm->logits();
  const int end = llm->position();
  ASSERT_GT(end - start, 32) << "the prompt needs three passes";

  llm->truncate(start);
  asked = 0;
  llm->set_interrupt([&] { return ++asked > per_pass + per_pass / 2; });  // in the second pass
  EXPECT_THROW(llm->append(prompt), Interrupted);
  EXPECT_EQ(llm->position(), start);
  llm->set_interrupt({});
  llm->append(prompt);
  EXPECT_EQ(llm->position(), end);
  EXPECT_EQ(llm->logits(), expected);

  llm->set_interrupt([] { return true; });
  EXPECT_THROW(llm->append_tokens({198}), Interrupted);
  EXPECT_EQ(llm->position(), end);
  llm->set_interrupt({});
}

TEST(LanguageModel, TapReturnsTheMarkedRowsFromTheSameForwardPass) {
  auto llm = tiny_llm(/*tap_layer=*/3);
  auto prompt =
      driver::first_turn("Go to the kitchen.", {frame_rows(16, 0.1f)}, frame_rows(16, 0.3f), true);
  const auto prefill = llm->append(prompt);
  EXPECT_EQ(prefill.tapped_rows, 16);
  ASSERT_EQ(prefill.tapped.size(), 1u);
  ASSERT_EQ(prefill.tapped[0].size(), 16u * 256u);
  // A different current frame changes the tapped rows; the same one reproduces them.
  llm->truncate(0);
  EXPECT_EQ(llm->append(prompt).tapped, prefill.tapped);
  llm->truncate(0);
  auto other =
      driver::first_turn("Go to the kitchen.", {frame_rows(16, 0.1f)}, frame_rows(16, 0.9f), true);
  EXPECT_NE(llm->append(other).tapped, prefill.tapped);
}

// Several tap layers come from one pass, each as a model tapping it alone returns it.
TEST(LanguageModel, SeveralTapLayersAreTheSingleTapsRows) {
  const auto files = test::tiny_backbone();
  LanguageModel::Options options;
  options.context = 1024;
  options.tap_layers = {3, 1};
  auto both = LanguageModel::load(files.llm_path, options);
  EXPECT_EQ(both->tap_layers(), (std::vector<int>{3, 1}));
  auto prompt =
      driver::first_turn("Go to the kitchen.", {frame_rows(16, 0.1f)}, frame_rows(16, 0.3f), true);
  const auto prefill = both->append(prompt);
  ASSERT_EQ(prefill.tapped.size(), 2u);
  EXPECT_NE(prefill.tapped[0], prefill.tapped[1]);
  EXPECT_EQ(tiny_llm(3)->append(prompt).tapped[0], prefill.tapped[0]);
  EXPECT_EQ(tiny_llm(1)->append(prompt).tapped[0], prefill.tapped[1]);
  options.tap_layers = {2, 2};
  EXPECT_THROW(LanguageModel::load(files.llm_path, options), Error);
}

// embed_tokens reads token_embd's rows from the file: the trainer's dequantized copy of the
// table holds the same values.
TEST(LanguageModel, EmbedTokensReturnsTheTokenEmbeddingRows) {
  const auto files = test::tiny_backbone();
  auto llm = tiny_llm();
  const std::vector<int32_t> tokens = {0, 76286, 151645, 9707};
  const auto rows = llm->embed_tokens(tokens);
  ASSERT_EQ(rows.size(), tokens.size() * 256u);
  const model::GgufFile file(files.llm_path);
  const model::TensorInfo* table = file.find_tensor("token_embd.weight");
  ASSERT_NE(table, nullptr);
  std::vector<uint16_t> row(256);
  for (size_t i = 0; i < tokens.size(); ++i) {
    ASSERT_EQ(table->type, GGML_TYPE_F16);
    file.read_tensor_bytes(*table, static_cast<uint64_t>(tokens[i]) * 512, 512, row.data());
    for (size_t d = 0; d < 256; ++d)
      ASSERT_EQ(rows[i * 256 + d], ggml_fp16_to_fp32(row[d])) << "token " << tokens[i];
  }
  EXPECT_THROW(llm->embed_tokens({-1}), Error);
  EXPECT_THROW(llm->embed_tokens({200000}), Error);
}

// A 500-step episode keeps at most one 32-step window in context (~2k positions here):
// the synthetic weights must keep every activation finite that far.
TEST(LanguageModel, ActivationsStayFiniteOverAFullWindow) {
  auto llm = tiny_llm(/*tap_layer=*/2, /*context=*/2560);
  std::vector<Segment> prompt =
      driver::first_turn("Go to the kitchen.", {}, frame_rows(16, 0.1f), false);
  for (int turn = 0; turn < 64; ++turn) {
    auto later = driver::later_turn(frame_rows(16, 0.01f * static_cast<float>(turn)), turn == 63);
    prompt.insert(prompt.end(), later.begin(), later.end());
  }
  const auto prefill = llm->append(prompt);
  EXPECT_GT(llm->position(), 1900);
  for (float v : llm->logits()) ASSERT_TRUE(std::isfinite(v));
  for (float v : prefill.tapped.at(0)) ASSERT_TRUE(std::isfinite(v));
}

// The rows kept for verifying a draft are the rows of those positions, whatever the window:
// a middle window must hold what the full one holds there.
TEST(LanguageModel, KeptLogitRowsAreThoseOfTheirPositions) {
  auto llm = tiny_llm();
  const auto prompt = driver::first_turn("Go to the kitchen.", {}, frame_rows(16, 0.2f), false);
  const std::vector<int32_t> draft = {151644, 77091, 198, 76286, 71858, 151645};
  auto with_draft = prompt;
  with_draft.push_back(Segment::from_tokens(draft));
  llm->append(with_draft, LogitRows{7, 0});
  ASSERT_EQ(llm->logit_row_count(), 7);
  const int vocab = llm->vocab_size();
  std::vector<std::vector<float>> full;
  for (int r = 0; r < 7; ++r) full.emplace_back(llm->logit_row(r), llm->logit_row(r) + vocab);
  EXPECT_EQ(std::vector<float>(llm->logit_row(6), llm->logit_row(6) + vocab), llm->logits());

  llm->truncate(0);
  llm->append(with_draft, LogitRows{3, 1});  // positions of draft[2], draft[3], draft[4]
  ASSERT_EQ(llm->logit_row_count(), 3);
  for (int r = 0; r < 3; ++r)
    for (int i = 0; i < vocab; i += 499)
      EXPECT_NEAR(llm->logit_row(r)[i], full[static_cast<size_t>(r + 3)][i], 1e-4f) << r;
  EXPECT_THROW(llm->logit_row(3), Error);
  const int position = llm->position();
  EXPECT_THROW(llm->append({Segment::from_tokens({1, 2})}, LogitRows{2, 1}), Error);
  EXPECT_THROW(llm->append({Segment::from_tokens({1, 2})}, LogitRows{0, 0}), Error);
  EXPECT_EQ(llm->position(), position);
}

TEST(LanguageModel, BadRequestsAreErrors) {
  EXPECT_THROW(tiny_llm(/*tap_layer=*/4), Error);  // hidden_states[4] is after the final norm
  EXPECT_THROW(tiny_llm(/*tap_layer=*/0), Error);
  auto llm = tiny_llm(-1, 64);
  EXPECT_THROW(llm->append({Segment::from_embeddings(std::vector<float>(100))}), Error);
  EXPECT_THROW(llm->append({Segment::from_embeddings(frame_rows(1, 0), true)}), Error);
  EXPECT_THROW(llm->append({Segment::from_embeddings(frame_rows(80, 0))}), Error);  // > context
  EXPECT_EQ(llm->position(), 0) << "a failed append must leave the cache as it was";
  EXPECT_THROW(llm->truncate(5), Error);
  EXPECT_THROW(LanguageModel::load(test::tiny_backbone().vision_path, {}), Error);
}

// The restricted head gives llama.cpp's full-head values on its rows, -infinity elsewhere,
// for several kept rows (a verified draft, where ggml-cpu uses llamafile's tinyBLAS for F32, F16
// and Q8_0) and for one (the plain kernels), and lifting the restriction restores the full
// rows, whether or not llama.cpp repacks the head.
TEST(LanguageModel, RestrictedLogitsAreTheFullHeadsValues) {
  const auto prompt = driver::first_turn("Go to the kitchen.", {}, frame_rows(16, 0.2f), false);
  const std::vector<int32_t> draft = {151644, 77091, 198, 76286, 71858, 151645};
  auto with_draft = prompt;
  with_draft.push_back(Segment::from_tokens(draft));
  const std::vector<int32_t> chosen = {76286, 71858, 151645, 6, 2};
  const std::string tiny = test::tiny_backbone().llm_path;
  const auto with_head = [&](const std::string& type) {
    quant::QuantizeOptions q;
    q.in_path = tiny;
    q.out_path = test::scratch_dir("restricted-head") + "/head-" + type + ".gguf";
    q.policy = quant::Policy::Custom;
    q.overrides = {{"^output\\.weight$", type}};
    quant::quantize_file(q);
    return q.out_path;
  };
  struct Case {
    std::string path;
    bool repack;
  };
  const std::vector<Case> cases = {{tiny, true},  // F16 head
                                   {std::string(EDGEVLN_REFERENCE_MODEL) + "/llm.gguf", true},
                                   {with_head("f32"), true},
                                   {with_head("q8_0"), true},
                                   {with_head("q6_K"), true},
                                   {with_head("q4_0"), true},  // repacked on AVX2 and NEON
                                   {with_head("q4_0"), false},
                                   {with_head("iq4_nl"), true}};
  for (const Case& c : cases) {
    LanguageModel::Options options;
    options.context = 1024;
    RuntimeOptions runtime;
    runtime.repack_weights = c.repack;
    auto llm = LanguageModel::load(c.path, options, runtime);
    const int vocab = llm->vocab_size();
    for (const LogitRows rows : {LogitRows{4, 0}, LogitRows{1, 0}}) {
      llm->truncate(0);
      llm->restrict_logits({});
      llm->append(with_draft, rows);
      const std::vector<float> full(llm->logit_row(0), llm->logit_row(0) + rows.count * vocab);
      llm->truncate(0);
      llm->restrict_logits(chosen);
      llm->append(with_draft, rows);
      ASSERT_EQ(llm->logit_row_count(), rows.count);
      for (int r = 0; r < rows.count; ++r) {
        const float* row = llm->logit_row(r);
        for (int32_t t : chosen)
          EXPECT_EQ(row[t], full[static_cast<size_t>(r) * vocab + t]) << c.path << " row " << r;
        EXPECT_EQ(row[7], -std::numeric_limits<float>::infinity());
      }
    }
    EXPECT_THROW(llm->restrict_logits({vocab}), Error);
  }
}

// Reading the weights into memory instead of mapping the file changes where they live, not
// what is computed: the same logits, bit for bit, with and without repacking.
TEST(LanguageModel, ReadAndMappedWeightsGiveTheSameLogits) {
  const std::string shipped = std::string(EDGEVLN_REFERENCE_MODEL) + "/llm.gguf";  // Q4_0 layers
  const auto prompt = driver::first_turn("Go to the kitchen.", {}, frame_rows(16, 0.3f), false);
  using Loading = RuntimeOptions::WeightLoading;
  std::vector<std::vector<float>> logits;
  for (const bool repack : {true, false}) {
    for (const Loading loading : {Loading::mapped, Loading::read, Loading::automatic}) {
      LanguageModel::Options options;
      options.context = 1024;
      RuntimeOptions runtime;
      runtime.threads = 1;
      runtime.repack_weights = repack;
      runtime.weight_loading = loading;
      auto llm = LanguageModel::load(shipped, options, runtime);
      llm->append(prompt, LogitRows{1, 0});
      logits.emplace_back(llm->logit_row(0), llm->logit_row(0) + llm->vocab_size());
    }
  }
  for (size_t i = 1; i < 3; ++i) EXPECT_EQ(logits[i], logits[0]) << "repacked, loading " << i;
  for (size_t i = 4; i < 6; ++i) EXPECT_EQ(logits[i], logits[3]) << "not repacked, loading " << i;
}
