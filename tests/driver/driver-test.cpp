#include <edgevln/edgevln.h>
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <limits>
#include <set>
#include <thread>

#include "common/splitmix64.h"
#include "driver/memory-schedule.h"
#include "test-support.h"

namespace edgevln::driver {

namespace {

// A recorded-like sequence: a room seen from a camera that turns slowly and sometimes moves,
// with metric depth and pose, so pruning has work to do.
Observation observation_at(int t) {
  Observation o;
  const int w = 96, h = 72;
  o.rgb = Image{w, h, std::vector<uint8_t>(static_cast<size_t>(w) * h * 3)};
  const int yaw_steps = (t / 6) % 24;  // 15 degrees each
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      uint8_t* p = &o.rgb.rgb[(static_cast<size_t>(y) * w + x) * 3];
      p[0] = static_cast<uint8_t>((x * 3 + yaw_steps * 40) % 256);
      p[1] = static_cast<uint8_t>((y * 5 + t) % 256);
      p[2] = static_cast<uint8_t>(((x / 12 + y / 12 + yaw_steps) % 2) * 200);
    }
  o.has_depth = true;
  o.depth = DepthImage{w, h, std::vector<float>(static_cast<size_t>(w) * h, 2.5f)};
  for (int x = 0; x < w / 4; ++x) o.depth.metres[x] = 0.0f;  // invalid readings stay unpruned
  o.has_pose = true;
  const float yaw = static_cast<float>(yaw_steps) * 3.14159265f / 12.0f;
  const float c = std::cos(yaw), s = std::sin(yaw);
  const float forward = 0.25f * static_cast<float>(t / 30);
  o.camera_to_world =
      Pose{{c, 0, s, -s * forward, 0, 1, 0, 1.25f, -s, 0, c, -c * forward, 0, 0, 0, 1}};
  const float f = (w / 2.0f) / std::tan(79.0f * 3.14159265f / 360.0f);
  o.intrinsics = Intrinsics{f, f, w / 2.0f, h / 2.0f};
  return o;
}

struct Models {
  std::unique_ptr<VisionEncoder> vision;
  std::unique_ptr<LanguageModel> llm;
};

Models tiny_models(int tap_layer) {
  const auto files = test::tiny_backbone();
  LanguageModel::Options options;
  options.context = 4096;
  options.sequences = 2;  // for the pipelined strategy; the others use sequence 0 alone
  if (tap_layer != -1) options.tap_layers = {tap_layer};
  return {VisionEncoder::load(files.vision_path), LanguageModel::load(files.llm_path, options)};
}

// `finish_background` lets the pipelined strategy's worker finish before each step, as behind
// chunks that take the robot long enough.
std::vector<StepResult> drive(Driver& driver, int steps, bool finish_background = false) {
  driver.reset("Walk past the sofa, turn left at the kitchen and stop by the fridge.");
  std::vector<StepResult> results;
  for (int t = 0; t < steps; ++t) {
    if (finish_background) driver.finish_background();
    results.push_back(driver.step(observation_at(t)));
  }
  return results;
}

double relative_difference(const std::vector<float>& a, const std::vector<float>& b) {
  double diff = 0, norm = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    diff += (a[i] - b[i]) * (a[i] - b[i]);
    norm += b[i] * b[i];
  }
  return std::sqrt(diff / norm);
}

}  // namespace

TEST(MemorySchedule, StreamVlnStrideRule) {
  EXPECT_EQ(memory_steps(0, 8), std::vector<int>{});
  EXPECT_EQ(memory_steps(32, 8), (std::vector<int>{0, 4, 8, 12, 16, 20, 24, 28}));
  EXPECT_EQ(memory_steps(64, 8), (std::vector<int>{0, 8, 16, 24, 32, 40, 48, 56}));
  EXPECT_EQ(memory_steps(35, 8), (std::vector<int>{0, 4, 8, 12, 16, 20, 24, 28}));  // drifted
  EXPECT_EQ(memory_steps(5, 8), (std::vector<int>{0, 1, 2, 3, 4}));
}

TEST(MemorySchedule, WhichFramesCanStillBecomeMemory) {
  const WindowSchedule unbounded{32, 8, 0};
  EXPECT_TRUE(may_become_memory(0, 100000, unbounded));
  EXPECT_TRUE(may_become_memory(4, 39, unbounded));   // s = 4 for t0 in 32..39
  EXPECT_FALSE(may_become_memory(4, 40, unbounded));  // s >= 5 from then on: 4 is no multiple
  EXPECT_TRUE(may_become_memory(60, 487, unbounded));
  EXPECT_FALSE(may_become_memory(3, 4, {32, 0, 0}));  // no memory at all
  // Chunks of at most 4: windows open at 32k..32k+3, so s = 4k exactly.
  const WindowSchedule chunks4{32, 8, 4};
  EXPECT_TRUE(may_become_memory(4, 5, chunks4));     // t0 = 32: s = 4
  EXPECT_FALSE(may_become_memory(5, 6, chunks4));    // s = 4, 8, ...: never a divisor
  EXPECT_FALSE(may_become_memory(4, 36, chunks4));   // the window of s = 4 has opened
  EXPECT_TRUE(may_become_memory(8, 40, chunks4));    // t0 = 64: s = 8
  EXPECT_TRUE(may_become_memory(60, 61, chunks4));   // t0 = 96: s = 12
  EXPECT_FALSE(may_become_memory(62, 63, chunks4));  // 62 = 2 * 31: no s = 4k divides it
  // Chunks of up to 10 let a window open at 40 or 41, where s = 5.
  EXPECT_TRUE(may_become_memory(5, 6, {32, 8, 10}));
}

// The rule must never drop a frame that a window later re-injects: simulate StreamVLN's
// window opening over random chunk lengths and check every memory frame was a candidate at
// every step from its own to its window's start.
TEST(MemorySchedule, NoMemoryFrameIsEverDropped) {
  uint64_t state = 7;
  for (int longest : {1, 3, 4, 6, 9, 0}) {
    for (int window : {8, 32}) {
      const WindowSchedule schedule{window, 8, longest};
      const int cap = longest > 0 ? longest : 12;
      int queued = 0;
      bool open = false;
      for (int step = 0; step < 600; ++step) {
        if (step > 0 && step % window == 0) open = false;
        if (queued == 0) {
          if (!open) {
            for (int f : memory_steps(step, schedule.memory_frames)) {
              for (int now = f; now <= step; ++now) {
                ASSERT_TRUE(may_become_memory(f, now, schedule))
                    << "frame " << f << " at " << now << ", window " << step << ", longest "
                    << longest << ", W " << window;
              }
            }
          }
          open = true;
          queued = 1 + static_cast<int>(splitmix64(&state) % static_cast<uint64_t>(cap));
        }
        --queued;
      }
    }
  }
}

// The acceptance test of the fast strategy: same actions and tapped features as the faithful
// loop over 100 observations (4 windows), with pruning on and a real action grammar.
TEST(Driver, FastAndFaithfulAgreeAcrossWindows) {
  auto models = tiny_models(/*tap_layer=*/3);
  DriverOptions options;
  options.constrain_to_actions = true;
  options.max_chunk_actions = 4;
  options.vision_features = true;
  options.strategy = DriverOptions::Strategy::Faithful;
  auto faithful = Driver::create(*models.vision, *models.llm, options);
  const auto expected = drive(*faithful, 100);
  options.strategy = DriverOptions::Strategy::Fast;
  auto fast = Driver::create(*models.vision, *models.llm, options);
  const auto actual = drive(*fast, 100);

  int generations = 0, windows = 0, faithful_decode = 0, fast_decode = 0, pruned = 0;
  for (size_t t = 0; t < expected.size(); ++t) {
    ASSERT_EQ(actual[t].action, expected[t].action) << "step " << t;
    ASSERT_EQ(actual[t].generated, expected[t].generated) << "step " << t;
    ASSERT_EQ(actual[t].window_start, expected[t].window_start) << "step " << t;
    EXPECT_EQ(actual[t].text, expected[t].text) << "step " << t;
    // Prefix reuse and the drafted stop token mean the fast strategy appends fewer positions.
    EXPECT_LE(actual[t].prefill_tokens, expected[t].prefill_tokens) << "step " << t;
    if (!expected[t].generated) continue;
    ++generations;
    windows += expected[t].window_start;
    faithful_decode += expected[t].decode_steps;
    fast_decode += actual[t].decode_steps;
    pruned += expected[t].prune.tokens_in - expected[t].prune.tokens_kept;
    EXPECT_EQ(actual[t].prune.tokens_kept, expected[t].prune.tokens_kept);
    ASSERT_EQ(actual[t].features.size(), 1u);
    ASSERT_EQ(actual[t].features[0].size(), 256u);
    EXPECT_LT(relative_difference(actual[t].features[0], expected[t].features[0]), 1e-4)
        << "step " << t;
    // The fast strategy's cached tower means are the faithful one's re-encoded ones.
    ASSERT_EQ(actual[t].vision_feature.size(), static_cast<size_t>(models.vision->tower_width()));
    EXPECT_EQ(actual[t].vision_feature, expected[t].vision_feature) << "step " << t;
    // The same decisions, so the same closest one, up to rounding: the default attention keeps
    // the KV cache in F16, and batches differ between the strategies (measured: ~2e-3).
    ASSERT_TRUE(std::isfinite(expected[t].decision_margin)) << "step " << t;
    EXPECT_GE(expected[t].decision_margin, 0.0f);
    EXPECT_NEAR(actual[t].decision_margin, expected[t].decision_margin, 1e-2f) << "step " << t;
  }
  EXPECT_GE(windows, 4);
  EXPECT_GT(generations, 20);
  EXPECT_GT(pruned, 0) << "the sequence re-sees surfaces: pruning must remove some tokens";
  EXPECT_LT(fast_decode, faithful_decode);

  // The pipelined strategy: the same actions, the faithful strategy's cache (so the same tapped
  // features to the bit), and the window starts find their prefix (instruction and memory
  // frames) prefilled, so the call appends only the turn.
  options.strategy = DriverOptions::Strategy::Pipelined;
  auto pipelined = Driver::create(*models.vision, *models.llm, options);
  const auto overlapped = drive(*pipelined, 100, /*finish_background=*/true);
  int window_starts = 0, prefilled_ahead = 0;
  for (size_t t = 0; t < expected.size(); ++t) {
    ASSERT_EQ(overlapped[t].action, expected[t].action) << "step " << t;
    EXPECT_EQ(overlapped[t].text, expected[t].text) << "step " << t;
    EXPECT_EQ(overlapped[t].features, expected[t].features) << "step " << t;
    if (!expected[t].window_start) continue;
    EXPECT_EQ(overlapped[t].prune.tokens_kept, expected[t].prune.tokens_kept) << "step " << t;
    ++window_starts;
    prefilled_ahead += overlapped[t].prefill_tokens < actual[t].prefill_tokens;
  }
  EXPECT_EQ(prefilled_ahead, window_starts)
      << "window starts whose prefix the worker had prefilled";
  // The next window's memory rows, built in the background, count in the driver's memory.
  pipelined->finish_background();
  EXPECT_GT(pipelined->memory().prefix_rows_bytes, 0u);
  std::set<Action> seen;
  for (const auto& r : expected) seen.insert(r.action);
  EXPECT_GE(seen.size(), 2u) << "the constrained tiny model should produce varied actions";
}

// The next window's prefix goes in the faithful strategy's forward passes on a sequence of its
// own, and a call interrupts background work and does the rest itself, so how much the worker
// did before the call, and when, changes no value: with the guard off, a run where the worker
// has no time (paused throughout), one where it finishes before each step and one where it has
// 20 ms at every step give the same margins and tapped features to the bit.
// Chunks of 1..4 leave memory frames that are no call's, encoded in the background.
TEST(Driver, PipelinedValuesDoNotDependOnTiming) {
  auto models = tiny_models(/*tap_layer=*/3);
  DriverOptions options;
  options.constrain_to_actions = true;
  options.max_chunk_actions = 4;
  options.redo_margin = 0;
  options.strategy = DriverOptions::Strategy::Pipelined;
  auto driver = Driver::create(*models.vision, *models.llm, options);
  driver->pause_background();  // every call does all of its work itself
  const auto rushed = drive(*driver, 100);
  driver->resume_background();
  const auto paced = drive(*driver, 100, /*finish_background=*/true);
  const auto leisurely = [&] {
    driver->reset("Walk past the sofa, turn left at the kitchen and stop by the fridge.");
    std::vector<StepResult> results;
    for (int t = 0; t < 100; ++t) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
      results.push_back(driver->step(observation_at(t)));
    }
    return results;
  }();
  int windows = 0, prefilled = 0;
  for (const auto* run : {&paced, &leisurely}) {
    for (size_t t = 0; t < rushed.size(); ++t) {
      const auto& a = rushed[t];
      const auto& b = (*run)[t];
      ASSERT_EQ(b.action, a.action) << "step " << t;
      ASSERT_EQ(b.generated, a.generated) << "step " << t;
      if (!a.generated) continue;
      EXPECT_EQ(b.decision_margin, a.decision_margin) << "step " << t;
      EXPECT_EQ(b.features, a.features) << "step " << t;
      EXPECT_EQ(b.prune.tokens_kept, a.prune.tokens_kept) << "step " << t;
      if (run != &paced || !a.window_start || t == 0) continue;
      ++windows;
      prefilled += b.prefill_tokens < a.prefill_tokens;
    }
  }
  EXPECT_EQ(windows, 3);
  EXPECT_EQ(prefilled, windows) << "memory windows whose prefix the worker had appended";

  DriverOptions one_sequence;
  one_sequence.strategy = DriverOptions::Strategy::Pipelined;
  LanguageModel::Options llm_options;
  auto single = LanguageModel::load(test::tiny_backbone().llm_path, llm_options);
  EXPECT_THROW(Driver::create(*models.vision, *single, one_sequence), Error)
      << "the pipelined strategy needs a second sequence";
}

// StreamVLN assumes 4-action chunks (its issue #80). Here a chunk of any length is executed
// whole; the cache is still dropped when the step index reaches a multiple of 32, and the next
// model call opens the window, with memory from frames 0, s, 2s, ... (s = t0 / 8).
TEST(Driver, ChunksOfOneToSixActionsAcrossWindowBoundaries) {
  auto models = tiny_models(-1);
  for (int max_actions = 1; max_actions <= 6; ++max_actions) {
    DriverOptions options;
    options.constrain_to_actions = true;
    options.max_chunk_actions = max_actions;
    options.prune.enabled = false;
    auto driver = Driver::create(*models.vision, *models.llm, options);
    const auto results = drive(*driver, 70);
    size_t queued = 0;
    bool open = false;
    int last_window_start = -1;
    for (const auto& r : results) {
      if (r.step > 0 && r.step % 32 == 0) open = false;
      EXPECT_EQ(r.generated, queued == 0) << "max " << max_actions << " step " << r.step;
      if (r.generated) {
        EXPECT_EQ(r.window_start, !open) << "max " << max_actions << " step " << r.step;
        EXPECT_GE(r.chunk.size(), 1u);
        EXPECT_LE(r.chunk.size(), static_cast<size_t>(max_actions));
        if (r.window_start) {
          last_window_start = r.step;
          EXPECT_EQ(r.prune.frames_in, 0);
        }
        open = true;
        queued = r.chunk.size();
      }
      --queued;
    }
    EXPECT_GE(last_window_start, 64) << "max " << max_actions;
  }
}

// StreamVLN's trained answers are always 4 actions: windows then open exactly at multiples of
// 32 and every memory frame was a call frame, so the fast strategy encodes each frame once.
TEST(Driver, FixedChunkLengthKeepsWindowsAligned) {
  auto models = tiny_models(-1);
  DriverOptions options;
  options.constrain_to_actions = true;
  options.min_chunk_actions = options.max_chunk_actions = 4;
  options.prune.enabled = false;
  auto driver = Driver::create(*models.vision, *models.llm, options);
  int encodings = 0;
  for (const auto& r : drive(*driver, 70)) {
    EXPECT_EQ(r.generated, r.step % 4 == 0) << r.step;
    EXPECT_EQ(r.window_start, r.step % 32 == 0) << r.step;
    if (r.generated) {
      EXPECT_EQ(r.chunk.size(), 4u) << r.step;
    }
    encodings += r.frames_encoded;
  }
  EXPECT_EQ(encodings, 18) << "one encoding per call frame, none for memory";
  options.min_chunk_actions = 5;
  EXPECT_THROW(Driver::create(*models.vision, *models.llm, options), Error);
}

TEST(Driver, DeterministicAndRejectsBadObservations) {
  auto models = tiny_models(-1);
  DriverOptions options;
  options.constrain_to_actions = true;
  options.random_image_phrase = true;
  options.phrase_seed = 9;
  auto driver = Driver::create(*models.vision, *models.llm, options);
  const auto a = drive(*driver, 40);
  const auto b = drive(*driver, 40);
  for (size_t t = 0; t < a.size(); ++t) EXPECT_EQ(a[t].action, b[t].action);
  EXPECT_THROW(driver->step(Observation{}), Error);
  Observation broken = observation_at(0);
  broken.rgb.rgb.resize(10);
  EXPECT_THROW(driver->step(broken), Error);
}

// A fast redo rebuilds the window's cache the way the faithful strategy builds it, and the
// window then stays faithful; the pipelined strategy's cache is the faithful one throughout, so
// a redo decodes only the answer again. With every window's first call redone (every call, for
// the pipelined strategy) both compute exactly the faithful logits: the same margins and
// tapped features to the bit, not only the same actions.
TEST(Driver, RedoneCallsAreBitForBitFaithful) {
  auto models = tiny_models(/*tap_layer=*/3);
  DriverOptions options;
  options.constrain_to_actions = true;
  options.min_chunk_actions = 2;
  options.max_chunk_actions = 4;
  options.random_image_phrase = true;
  options.strategy = DriverOptions::Strategy::Faithful;
  auto faithful = Driver::create(*models.vision, *models.llm, options);
  EXPECT_EQ(faithful->options().redo_margin, 0.0f) << "the faithful strategy has nothing to redo";
  const auto expected = drive(*faithful, 70);
  for (auto strategy : {DriverOptions::Strategy::Fast, DriverOptions::Strategy::Pipelined}) {
    options.strategy = strategy;
    options.redo_margin = 1e30f;
    auto driver = Driver::create(*models.vision, *models.llm, options);
    const auto actual = drive(*driver, 70);
    for (size_t t = 0; t < expected.size(); ++t) {
      ASSERT_EQ(actual[t].generated, expected[t].generated) << "step " << t;
      ASSERT_EQ(actual[t].action, expected[t].action) << "step " << t;
      if (!expected[t].generated) continue;
      EXPECT_TRUE(actual[t].redone) << strategy_name(strategy) << " step " << t;
      EXPECT_EQ(actual[t].text, expected[t].text) << "step " << t;
      EXPECT_EQ(actual[t].decision_margin, expected[t].decision_margin)
          << strategy_name(strategy) << " step " << t;
      ASSERT_EQ(actual[t].features.size(), 1u);
      EXPECT_EQ(actual[t].features[0], expected[t].features[0])
          << strategy_name(strategy) << " step " << t;
      if (expected[t].window_start || strategy == DriverOptions::Strategy::Pipelined) {
        EXPECT_GT(actual[t].timings.redo_ms, 0.0) << "a redone call, step " << t;
      } else {  // the rest of the window is computed the faithful way directly
        EXPECT_EQ(actual[t].timings.redo_ms, 0.0) << "step " << t;
        EXPECT_EQ(actual[t].decode_steps, expected[t].decode_steps) << "step " << t;
        EXPECT_EQ(actual[t].prefill_tokens, expected[t].prefill_tokens) << "step " << t;
      }
    }
    // Only the fast strategy keeps the window's turns to rebuild them.
    EXPECT_EQ(driver->memory().redo_log_bytes > 0, strategy == DriverOptions::Strategy::Fast);
  }
  options.strategy = DriverOptions::Strategy::Fast;
  options.redo_margin = 0;
  auto never = Driver::create(*models.vision, *models.llm, options);
  for (const auto& r : drive(*never, 40)) EXPECT_FALSE(r.redone) << "step " << r.step;
  EXPECT_EQ(never->memory().redo_log_bytes, 0u);
  options.redo_margin = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(Driver::create(*models.vision, *models.llm, options), Error);
}

// The default bound comes from a probe of batched against single-row logits: small but not
// zero with the F16 KV cache, and decisions below it are redone.
TEST(Driver, RedoMarginIsCalibratedFromTheModel) {
  auto models = tiny_models(-1);
  DriverOptions options;
  options.constrain_to_actions = true;
  options.min_chunk_actions = options.max_chunk_actions = 4;
  auto driver = Driver::create(*models.vision, *models.llm, options);
  const float bound = driver->options().redo_margin;
  EXPECT_GT(bound, 0.0f);
  EXPECT_LT(bound, 0.5f) << "the tiny model's measured batch differences are ~1e-3";
  auto again = Driver::create(*models.vision, *models.llm, options);
  EXPECT_EQ(again->options().redo_margin, bound) << "the probe is deterministic";
  int calls = 0;
  for (const auto& r : drive(*driver, 70)) {
    if (!r.generated) continue;
    ++calls;
    if (!r.redone) {
      EXPECT_GE(r.decision_margin, bound) << "a closer call is redone, step " << r.step;
    }
  }
  EXPECT_EQ(calls, 18);
}

// Background work meets a reset, a pause from outside and the driver's end: the next episode
// is what a fresh driver gives, and nothing leaks (the sanitizer build runs this).
TEST(Driver, PipelinedSurvivesResetPauseAndDestruction) {
  auto models = tiny_models(-1);
  DriverOptions options;
  options.constrain_to_actions = true;
  options.min_chunk_actions = options.max_chunk_actions = 4;
  options.strategy = DriverOptions::Strategy::Pipelined;
  auto fresh = Driver::create(*models.vision, *models.llm, options);
  const auto expected = drive(*fresh, 40);
  fresh.reset();

  auto driver = Driver::create(*models.vision, *models.llm, options);
  driver->reset("Go to the bedroom.");
  for (int t = 0; t < 29; ++t) driver->step(observation_at(t));  // the next window is queued
  const auto again = drive(*driver, 40);  // reset while that prefix may be running
  for (size_t t = 0; t < expected.size(); ++t)
    ASSERT_EQ(again[t].action, expected[t].action) << "step " << t;

  driver->reset("Go to the bedroom.");
  driver->pause_background();       // what serve does before lending the models to another session
  driver->step(observation_at(0));  // reports the first window's prefix, prefilled before
  for (int t = 1; t < 12; ++t) {
    const auto r = driver->step(observation_at(t));
    EXPECT_EQ(r.timings.background_ms, 0.0) << "no job runs while paused, step " << t;
  }
  driver->resume_background();
  for (int t = 12; t < 30; ++t) driver->step(observation_at(t));
  driver.reset();  // destroyed with its next window's prefix queued or running

  // Chunks of 1..3 leave memory frames that are not call frames, encoded in the background;
  // held back by a pause, some of those jobs find their frame evicted when they run.
  options.min_chunk_actions = 1;
  options.max_chunk_actions = 3;
  auto uneven = Driver::create(*models.vision, *models.llm, options);
  uneven->reset("Go to the bedroom.");
  uneven->pause_background();
  for (int t = 0; t < 80; ++t) uneven->step(observation_at(t));
  uneven->resume_background();
  for (int t = 80; t < 110; ++t) EXPECT_NO_THROW(uneven->step(observation_at(t))) << "step " << t;
}

}  // namespace edgevln::driver
