// `edgevln train-backbone` end to end on the micro backbone: an expert round and an on-policy
// round in the real simulator and driver, the files it promises, and resuming.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "common/atomic-file.h"
#include "eval/episode-generator.h"
#include "test-support.h"
#include "train/imitation-run.h"
#include "train/train-fixtures.h"

using namespace edgevln;
namespace fs = std::filesystem;

namespace {

struct RunFiles {
  SynthResult backbone;
  std::string train, val;
};

RunFiles run_files() {
  RunFiles f{test::micro_backbone(true, true),
             test::scratch_dir("imitation-episodes") + "/train.json.gz",
             test::scratch_dir("imitation-episodes") + "/val.json.gz"};
  for (const auto& [split, path] : {std::pair{"train", f.train}, std::pair{"val_unseen", f.val}}) {
    eval::EpisodesOptions g;
    g.split = split;
    g.count = 4;
    g.seed = 1;
    g.out_path = path;
    g.progress = false;
    eval::write_episode_files(g);
  }
  return f;
}

train::ImitationRunOptions small_run(const RunFiles& f, const std::string& out) {
  train::ImitationRunOptions o;
  o.init_llm = f.backbone.llm_path;
  o.vision = f.backbone.vision_path;
  o.episodes_path = f.train;
  o.val_path = f.val;
  o.val_count = 1;
  o.expert_episodes = 2;
  o.on_policy_episodes = 1;
  o.rollout_steps = 40;
  o.rounds = 2;
  o.epochs = 1;
  o.expert_takeover = 0.5;
  o.keyframe_weight = 3;
  o.expert_tolerance = 0.75;
  o.cosine_decay = true;
  o.warmup_steps = 1;
  o.threads = 1;
  o.progress = false;
  o.out_dir = out;
  return o;
}

std::vector<std::string> lines(const std::string& path) {
  std::ifstream in(path);
  std::vector<std::string> out;
  for (std::string line; std::getline(in, line);) out.push_back(line);
  return out;
}

}  // namespace

TEST(ImitationRun, WritesTheTrainedPairCurvesAndResumes) {
  const RunFiles f = run_files();
  const std::string out = test::scratch_dir("imitation-run");
  fs::remove_all(out);

  // Round 0 only, then the same run asked for two rounds: round 0 is not trained again.
  auto first = small_run(f, out);
  first.rounds = 1;
  ASSERT_EQ(train::run_imitation(first), 0);
  const auto after_first = lines(out + "/curve.jsonl");
  ASSERT_EQ(after_first.size(), 3u);  // collect, epoch, closed-loop evaluation
  EXPECT_NE(after_first[0].find("\"success_rate\":1.0"), std::string::npos) << after_first[0];
  EXPECT_NE(after_first[1].find("\"val_keyframe_accuracy\""), std::string::npos) << after_first[1];

  ASSERT_EQ(train::run_imitation(small_run(f, out)), 0);
  const auto after_second = lines(out + "/curve.jsonl");
  ASSERT_EQ(after_second.size(), 6u);
  for (size_t i = 0; i < after_first.size(); ++i) EXPECT_EQ(after_second[i], after_first[i]);
  EXPECT_NE(after_second[3].find("\"round\":1"), std::string::npos);
  EXPECT_NE(after_second[3].find("\"expert_takeovers\""), std::string::npos) << after_second[3];
  for (const char* name : {"llm.gguf", "vision.gguf", "recipe.json", "checkpoint.gguf",
                           "round-0/llm.gguf", "round-1/llm.gguf", "round-1/val/results.jsonl"})
    EXPECT_TRUE(fs::exists(out + "/" + name)) << name;
  EXPECT_EQ(read_file(out + "/llm.gguf"), read_file(out + "/round-1/llm.gguf"));
  const std::string recipe = read_file(out + "/recipe.json");
  EXPECT_NE(recipe.find("\"keyframe_weight\": 3"), std::string::npos) << recipe;
  EXPECT_NE(recipe.find("\"expert_tolerance\": 0.75"), std::string::npos) << recipe;

  // A finished run asked again does nothing new.
  const std::string model = read_file(out + "/llm.gguf");
  ASSERT_EQ(train::run_imitation(small_run(f, out)), 0);
  EXPECT_EQ(lines(out + "/curve.jsonl"), after_second);
  EXPECT_EQ(read_file(out + "/llm.gguf"), model);
}

TEST(ImitationRun, BadInputNamesTheProblem) {
  const RunFiles f = run_files();
  auto o = small_run(f, test::scratch_dir("imitation-bad"));
  o.episodes_path = f.train + ".missing";
  try {
    train::run_imitation(o);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(".missing"), std::string::npos) << e.what();
  }
  o = small_run(f, test::scratch_dir("imitation-bad"));
  o.rounds = 0;
  EXPECT_THROW(train::run_imitation(o), Error);
  o = small_run(f, test::scratch_dir("imitation-bad"));
  o.expert_takeover = 1.5;
  EXPECT_THROW(train::run_imitation(o), Error);
  o.expert_takeover = 0;
  o.warmup_steps = -1;
  EXPECT_THROW(train::run_imitation(o), Error);
  o.warmup_steps = 0;
  o.expert_tolerance = 0.25;
  try {
    train::run_imitation(o);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--expert-tolerance"), std::string::npos) << e.what();
  }
}
