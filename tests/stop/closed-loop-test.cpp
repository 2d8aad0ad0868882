// Stop heads in the closed loop on the real driver and simulator: the collection's files and
// their resumption after a killed run, bad collections, the camera-height visibility test, and
// the replay of a head over a collection against the driver actually running with it.
#include <edgevln/edgevln.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "common/atomic-file.h"
#include "eval/driver-agent.h"
#include "eval/episode-generator.h"
#include "eval/evaluator.h"
#include "stop/collector.h"
#include "stop/goal-label.h"
#include "stop/head-dataset.h"
#include "stop/head-file.h"
#include "stop/rollout-replay.h"
#include "test-support.h"

using namespace edgevln;
namespace fs = std::filesystem;

namespace {

std::string episodes_file() {
  static const std::string path = test::episodes_file("val_unseen", 8, 3, "stop-closed-loop");
  return path;
}

// The tiny synthetic backbone tapping `taps`, answering 4-action chunks as a trained
// StreamVLN does.
struct Backbone {
  std::unique_ptr<VisionEncoder> vision;
  std::unique_ptr<LanguageModel> llm;
  DriverOptions options;
};

Backbone tiny(const std::vector<int>& taps) {
  const auto files = test::tiny_backbone();
  Backbone b;
  LanguageModel::Options o;
  o.context = 4096;
  o.tap_layers = taps;
  RuntimeOptions runtime;
  runtime.threads = 1;
  b.llm = LanguageModel::load(files.llm_path, o, runtime);
  b.vision = VisionEncoder::load(files.vision_path, runtime);
  b.options.constrain_to_actions = true;
  b.options.min_chunk_actions = b.options.max_chunk_actions = 4;
  return b;
}

eval::EvalOptions run_options(const std::string& out) {
  eval::EvalOptions o;
  o.episodes_path = episodes_file();
  o.out_dir = out;
  o.camera.width = 160;
  o.camera.height = 120;
  o.max_steps = 120;
  o.progress = false;
  return o;
}

stop::CollectionMeta meta_of(const Backbone& b) {
  stop::CollectionMeta m;
  m.llm = "tiny";
  m.llm_sha256 = "tiny-sha";
  m.vision = "tiny-vision";
  m.vision_sha256 = "tiny-vision-sha";
  m.llm_width = b.llm->embedding_dim();
  m.llm_layers = b.llm->layer_count();
  m.tower_width = b.vision->tower_width();
  m.tap_layers = b.llm->tap_layers();
  return m;
}

void collect(Backbone& b, const std::string& out, const std::string& source = "own") {
  stop::CollectOptions o;
  o.run = run_options(out);
  o.source = source;
  b.options.vision_features = true;
  auto driver = Driver::create(*b.vision, *b.llm, b.options);
  stop::run_collect(o, *driver, *b.llm, meta_of(b));
}

// Everything but the wall time of each episode line.
std::vector<std::string> comparable_lines(const std::string& path) {
  std::vector<std::string> lines;
  std::ifstream in(path);
  for (std::string line; std::getline(in, line);) {
    auto j = nlohmann::json::parse(line);
    j["result"].erase("wall_s");
    lines.push_back(j.dump());
  }
  return lines;
}

using test::error_of;

}  // namespace

// A run killed after writing an episode's features but before its line: the rerun cuts the
// torn tail and ends with the uninterrupted run's files.
TEST(Collection, ResumesAKilledRunToTheUninterruptedRunsFiles) {
  Backbone b = tiny(stop::default_tap_layers(4));
  const std::string dir = test::scratch_dir("stop-collect");
  fs::remove_all(dir + "/straight");
  fs::remove_all(dir + "/killed");
  collect(b, dir + "/straight");
  collect(b, dir + "/killed");
  const auto straight = comparable_lines(dir + "/straight/episodes.jsonl");
  ASSERT_EQ(straight.size(), 8u);
  // Cut the second run back to 3 episodes, plus the torn writes of the fourth.
  const std::string lines = read_file(dir + "/killed/episodes.jsonl");
  size_t at = 0;
  for (int i = 0; i < 3; ++i) at = lines.find('\n', at) + 1;
  write_file_atomic(dir + "/killed/episodes.jsonl", lines.substr(0, at) + lines.substr(at, 40));
  const stop::Collection full({dir + "/straight"});
  const uint64_t kept = full.episodes()[3].offset * sizeof(float);  // where the fourth begins
  fs::resize_file(dir + "/killed/features.f32", kept + 1000);       // part of the fourth's features
  collect(b, dir + "/killed");
  EXPECT_EQ(comparable_lines(dir + "/killed/episodes.jsonl"), straight);
  EXPECT_EQ(read_file(dir + "/killed/features.f32"), read_file(dir + "/straight/features.f32"));
  // A resumed run must be the same run.
  b.options.max_chunk_actions = 4;
  stop::CollectOptions other;
  other.run = run_options(dir + "/killed");
  other.source = "expert";
  auto driver = Driver::create(*b.vision, *b.llm, b.options);
  EXPECT_NE(error_of([&] { stop::run_collect(other, *driver, *b.llm, meta_of(b)); }).find("source"),
            std::string::npos);
}

TEST(Collection, BadCollectionsGetAnErrorNamingTheFileAndField) {
  Backbone b = tiny({3});
  const std::string dir = test::scratch_dir("stop-collect-bad");
  fs::remove_all(dir + "/good");
  collect(b, dir + "/good");
  const stop::Collection good({dir + "/good"});
  ASSERT_EQ(good.episodes().size(), 8u);
  EXPECT_NE(error_of([&] { good.hidden_offset(2); }).find("collect again with --tap-layer 2"),
            std::string::npos);

  // Features cut short: the index points past the end of the file.
  fs::remove_all(dir + "/short");
  fs::copy(dir + "/good", dir + "/short");
  fs::resize_file(dir + "/short/features.f32", fs::file_size(dir + "/good/features.f32") - 4);
  EXPECT_NE(error_of([&] { stop::Collection({dir + "/short"}); }).find("features.f32: holds"),
            std::string::npos);

  // A label that is not a number (JSON has no NaN: it reads null).
  fs::remove_all(dir + "/nan");
  fs::copy(dir + "/good", dir + "/nan");
  std::string text = read_file(dir + "/nan/episodes.jsonl");
  const size_t d = text.find("\"distances\":[") + 13;
  text.replace(d, text.find(',', d) - d, "null");
  write_file_atomic(dir + "/nan/episodes.jsonl", text);
  const std::string nan_error = error_of([&] { stop::Collection({dir + "/nan"}); });
  EXPECT_NE(
      nan_error.find("episodes.jsonl:1: field distances[0]: found null, expected a finite number"),
      std::string::npos)
      << nan_error;

  // Two backbones in one collection.
  fs::remove_all(dir + "/mixed");
  fs::create_directories(dir + "/mixed");
  auto meta = nlohmann::json::parse(read_file(dir + "/good/collection.json"));
  for (const char* suffix : {"", "-shard-1-of-2"}) {
    for (const char* name : {"episodes", "features"}) {
      const std::string ext = std::string(name) == "episodes" ? ".jsonl" : ".f32";
      fs::copy_file(dir + "/good/" + name + ext, dir + "/mixed/" + name + suffix + ext);
    }
    write_file_atomic(dir + "/mixed/collection" + std::string(suffix) + ".json", meta.dump());
    meta["backbone"]["llm_sha256"] = "another";
  }
  const std::string mixed = error_of([&] { stop::Collection({dir + "/mixed"}); });
  EXPECT_NE(mixed.find("backbone.llm_sha256: found another"), std::string::npos) << mixed;

  // A head trained on the features of another backbone.
  stop::HeadConfig c = stop::default_head_config(stop::HeadKind::Latte, 256, 64, 3);
  c.backbone_llm_sha256 = "0123456789abcdef0123";
  const std::string head = dir + "/head.gguf";
  stop::write_head_file(head, {c, stop::initial_weights(c, 1)});
  EXPECT_NE(error_of([&] {
              stop::require_same_backbone(*StopHead::load(head), good);
            }).find("edgevln.stop_head.backbone.llm_sha256: found 0123456789abcdef"),
            std::string::npos);
  // And one whose widths do not fit this backbone.
  stop::HeadConfig wide = stop::default_head_config(stop::HeadKind::MlpHidden, 512, 64, 3);
  stop::write_head_file(head, {wide, stop::initial_weights(wide, 1)});
  EXPECT_NE(error_of([&] {
              Driver::create(*b.vision, *b.llm, b.options, StopHead::load(head).get());
            }).find("edgevln.stop_head.hidden_width: found 512, expected 256"),
            std::string::npos);
  stop::HeadConfig deep = stop::default_head_config(stop::HeadKind::Latte, 256, 64, 2);
  stop::write_head_file(head, {deep, stop::initial_weights(deep, 1)});
  EXPECT_NE(
      error_of([&] {
        Driver::create(*b.vision, *b.llm, b.options, StopHead::load(head).get());
      }).find("edgevln.stop_head.tap_layer: found 2, expected one of the layers the LLM taps"),
      std::string::npos);
}

TEST(GoalLabel, CameraHeightVisibility) {
  Observation obs;
  obs.has_pose = obs.has_depth = true;  // identity pose: at the origin, looking along -z
  obs.intrinsics = {80, 80, 80, 60};    // 160 x 120, HFOV 90 degrees
  obs.depth = {160, 120, std::vector<float>(160 * 120, 5.0f)};
  EXPECT_TRUE(stop::goal_in_sight(obs, {0, 0, -3}));     // ahead, before the wall at 5 m
  EXPECT_FALSE(stop::goal_in_sight(obs, {0, 0, -6}));    // behind that wall
  EXPECT_FALSE(stop::goal_in_sight(obs, {0, 0, 3}));     // behind the camera
  EXPECT_FALSE(stop::goal_in_sight(obs, {4, 0, -3}));    // 53 degrees off: outside the image
  EXPECT_TRUE(stop::goal_in_sight(obs, {2, 0, -3}));     // 34 degrees off: inside
  EXPECT_TRUE(stop::goal_in_sight(obs, {0.1, 0, 0.1}));  // standing on it
  // A pillar in the column the goal falls in, at the camera's height only.
  for (int v : {59, 60}) obs.depth.metres[static_cast<size_t>(v) * 160 + 80] = 1.0f;
  EXPECT_FALSE(stop::goal_in_sight(obs, {0, 0, -3}));
  EXPECT_EQ(stop::goal_rank(2.0, true, 5, 7), 0.6f);
  EXPECT_EQ(stop::goal_rank(2.0, true, 8, 7), 0.0f);  // after the closest approach
  EXPECT_EQ(stop::goal_rank(2.0, false, 5, 7), 0.0f);
  EXPECT_EQ(stop::goal_rank(6.0, true, 5, 7), 0.0f);
  EXPECT_EQ(stop::closest_approach_step({5, 4, 3, 3, 4}), 2);
}

// The replay of a head over the backbone's own rollouts is what the driver does with the head:
// the same actions and metrics in every episode, the episodes it ended included.
TEST(StopHeadClosedLoop, ReplayOverACollectionIsTheDriverRunningWithTheHead) {
  Backbone b = tiny({3});
  const std::string dir = test::scratch_dir("stop-replay");
  fs::remove_all(dir);
  collect(b, dir + "/own");
  const stop::Collection collection({dir + "/own"});
  // A LATTE head with its input statistics from these features, and a trigger at the middle of
  // its ranks, so that it ends some episodes and not others.
  stop::HeadConfig c = stop::default_head_config(stop::HeadKind::Latte, 256, 64, 3);
  stop::HeadFile head{c, stop::initial_weights(c, 4)};
  stop::fit_standardisation(c, stop::head_episodes(collection, c, "all"), head.weights);
  const std::string path = dir + "/head.gguf";
  stop::write_head_file(path, head);
  std::vector<float> all;
  for (const auto& r : stop::rank_episodes(*StopHead::load(path), collection))
    all.insert(all.end(), r.begin(), r.end());
  std::sort(all.begin(), all.end());
  head.config.trigger = {all[all.size() / 2], 0.0f, 3};
  stop::write_head_file(path, head);
  const auto loaded = StopHead::load(path);
  const auto ranks = stop::rank_episodes(*loaded, collection);

  b.options.vision_features = false;
  auto driver = Driver::create(*b.vision, *b.llm, b.options, loaded.get());
  int fired_steps = 0;
  eval::EvalOptions o = run_options(dir + "/closed");
  o.agent_name = "driver+latte";
  eval::run_eval(
      o, eval::driver_agent_factory(*driver, [&](const eval::Episode&, const StepResult& s) {
        fired_steps += s.stop_head_fired;
        if (s.generated) {
          EXPECT_FALSE(std::isnan(s.stop_rank));
        }
      }));
  const auto closed = eval::read_results_file(dir + "/closed/results.jsonl", false);
  ASSERT_EQ(closed.size(), collection.episodes().size());
  int fired = 0;
  for (size_t i = 0; i < closed.size(); ++i) {
    const int at = stop::first_firing(ranks[i], loaded->trigger());
    fired += at >= 0;
    const eval::EpisodeResult replayed =
        stop::replay_episode(collection.episodes()[i], at, "driver+latte");
    EXPECT_EQ(replayed.actions, closed[i].actions) << "episode " << closed[i].episode_id;
    EXPECT_EQ(replayed.success, closed[i].success);
    EXPECT_DOUBLE_EQ(replayed.ne, closed[i].ne);
    EXPECT_DOUBLE_EQ(replayed.spl, closed[i].spl);
    EXPECT_DOUBLE_EQ(replayed.tl, closed[i].tl);
    EXPECT_DOUBLE_EQ(replayed.ndtw, closed[i].ndtw);
    EXPECT_EQ(replayed.os, closed[i].os);
    EXPECT_EQ(replayed.collisions, closed[i].collisions);
  }
  std::printf("the head ended %d of %zu episodes\n", fired, closed.size());
  EXPECT_GT(fired, 0);
  EXPECT_LT(fired, static_cast<int>(closed.size()));
  EXPECT_EQ(fired_steps, fired);
}

// The head's STOP replaces the first action of its call's chunk, once an episode: a driver
// stepped past it goes on with the rest of the chunk, and makes the model calls it makes
// without a head, the same ones.
TEST(StopHeadClosedLoop, TheHeadFiresOnceAndTheCallScheduleStaysTheBackbones) {
  Backbone b = tiny({3});
  stop::HeadConfig c = stop::default_head_config(stop::HeadKind::Latte, 256, 64, 3);
  c.trigger = {0.0f, 0.0f, 3};  // fires at the third decision
  const std::string path = test::scratch_dir("stop-fires-once") + "/latte.gguf";
  stop::write_head_file(path, {c, stop::initial_weights(c, 8)});
  const auto head = StopHead::load(path);
  const auto frame = [](int t) {
    Image image{32, 24, std::vector<uint8_t>(32 * 24 * 3)};
    for (size_t i = 0; i < image.rgb.size(); ++i)
      image.rgb[i] = static_cast<uint8_t>((i * 7 + static_cast<size_t>(t) * 31) % 251);
    Observation o;
    o.rgb = image;
    return o;
  };
  // One driver after the other: they share the LLM's one KV cache.
  std::vector<StepResult> without;
  {
    auto plain = Driver::create(*b.vision, *b.llm, b.options);
    plain->reset("Go to the kitchen.");
    for (int t = 0; t < 24; ++t) without.push_back(plain->step(frame(t)));
  }
  auto with_head = Driver::create(*b.vision, *b.llm, b.options, head.get());
  with_head->reset("Go to the kitchen.");
  int fired = 0;
  for (int t = 0; t < 24; ++t) {
    const StepResult& a = without[static_cast<size_t>(t)];
    const StepResult h = with_head->step(frame(t));
    ASSERT_EQ(h.generated, a.generated) << "step " << t;
    EXPECT_EQ(h.chunk, a.chunk) << "step " << t;
    if (h.stop_head_fired) {
      ++fired;
      EXPECT_EQ(t, 8);  // the third call of 4-action chunks
      EXPECT_EQ(h.action, Action::Stop);
    } else {
      EXPECT_EQ(h.action, a.action) << "step " << t;
    }
    EXPECT_EQ(std::isnan(h.stop_rank), !h.generated) << "step " << t;
  }
  EXPECT_EQ(fired, 1);
}
