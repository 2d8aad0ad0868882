// `edgevln train-backbone` end to end on the micro backbone: an expert round and an on-policy
// round in the real simulator and driver, the files it promises, and resuming.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "common/atomic-file.h"
#include "eval/episode-generator.h"
#include "model/gguf-file.h"
#include "test-support.h"
#include "train/backbone-trainer.h"
#include "train/imitation-run.h"
#include "train/train-fixtures.h"

using namespace edgevln;
namespace fs = std::filesystem;

namespace {

struct RunFiles {
  model::SynthResult backbone;
  std::string train, val;
};

RunFiles run_files() {
  return {test::micro_backbone(true, true),
          test::episodes_file("train", 4, 1, "imitation-episodes"),
          test::episodes_file("val_unseen", 4, 1, "imitation-episodes")};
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
  o.expert_takeover = {0.5};
  o.expert_noise = 0.2;
  o.keyframe_weight = 3;
  o.expert_tolerance = 0.75;
  o.free_space_poses = 3;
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

// Each refusal names what it refuses.
void expect_refused(const train::ImitationRunOptions& o, const std::string& named) {
  try {
    train::run_imitation(o);
    ADD_FAILURE() << "expected an error naming " << named;
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(named), std::string::npos) << e.what();
  }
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
  EXPECT_NE(after_first[0].find("\"free_space_frames\":6"), std::string::npos) << after_first[0];
  EXPECT_GT(nlohmann::json::parse(after_first[0]).at("collect").at("noisy_steps"), 0)
      << after_first[0];
  EXPECT_NE(after_first[1].find("\"val_keyframe_accuracy\""), std::string::npos) << after_first[1];

  ASSERT_EQ(train::run_imitation(small_run(f, out)), 0);
  const auto after_second = lines(out + "/curve.jsonl");
  ASSERT_EQ(after_second.size(), 6u);
  for (size_t i = 0; i < after_first.size(); ++i) EXPECT_EQ(after_second[i], after_first[i]);
  EXPECT_NE(after_second[3].find("\"round\":1"), std::string::npos);
  EXPECT_NE(after_second[3].find("\"expert_takeovers\""), std::string::npos) << after_second[3];
  // The resumed command rebuilt round 0's data, frames included: round 1 trains on all of it.
  const auto field = [&](size_t line, const char* key, const char* name) {
    return nlohmann::json::parse(after_second[line]).at(key).at(name).get<size_t>();
  };
  const size_t round0_windows = field(0, "collect", "windows");
  const size_t round1_windows = field(3, "collect", "windows");
  EXPECT_EQ(nlohmann::json::parse(after_second[1]).at("sequences"), round0_windows + 6);
  EXPECT_EQ(nlohmann::json::parse(after_second[4]).at("sequences"),
            round0_windows + 6 + round1_windows);
  for (const char* name : {"llm.gguf", "vision.gguf", "recipe.json", "checkpoint.gguf",
                           "round-0/llm.gguf", "round-1/llm.gguf", "round-1/val/results.jsonl"})
    EXPECT_TRUE(fs::exists(out + "/" + name)) << name;
  EXPECT_EQ(read_file(out + "/llm.gguf"), read_file(out + "/round-1/llm.gguf"));
  // The recipe has one entry per command that trained: rounds 1 from the start, then 2
  // resumed at round 1.
  const std::string recipe = read_file(out + "/recipe.json");
  const auto invocations = nlohmann::json::parse(recipe).at("invocations");
  ASSERT_EQ(invocations.size(), 2u) << recipe;
  EXPECT_EQ(invocations[0].at("finished"), true);
  EXPECT_TRUE(invocations[0].at("wall_s").is_number());
  EXPECT_EQ(invocations[0].at("rounds"), 1);
  EXPECT_EQ(invocations[0].at("resumed_from").at("round"), 0);
  EXPECT_EQ(invocations[1].at("rounds"), 2);
  EXPECT_EQ(invocations[1].at("resumed_from").at("round"), 1);
  EXPECT_EQ(invocations[1].at("keyframe_weight"), 3);
  EXPECT_EQ(invocations[1].at("expert_tolerance"), 0.75);
  EXPECT_EQ(invocations[1].at("free_space_poses"), 3);
  EXPECT_EQ(invocations[1].at("expert_noise"), 0.2);
  EXPECT_EQ(invocations[1].at("lr_schedule"), "cosine");

  // A finished run asked again does nothing new.
  const std::string model = read_file(out + "/llm.gguf");
  ASSERT_EQ(train::run_imitation(small_run(f, out)), 0);
  EXPECT_EQ(lines(out + "/curve.jsonl"), after_second);
  EXPECT_EQ(read_file(out + "/llm.gguf"), model);
  EXPECT_EQ(read_file(out + "/recipe.json"), recipe);
}

TEST(ImitationRun, TakeoverIsSetPerOnPolicyRound) {
  const RunFiles f = run_files();
  const std::string out = test::scratch_dir("imitation-takeover");
  fs::remove_all(out);
  auto o = small_run(f, out);
  o.rounds = 3;
  o.on_policy_episodes = 2;
  o.free_space_poses = 0;
  o.expert_noise = 0;
  o.expert_takeover = {0, 1};  // round 1 drives alone, round 2 always hands over
  ASSERT_EQ(train::run_imitation(o), 0);
  std::vector<nlohmann::json> collections;
  for (const auto& line : lines(out + "/curve.jsonl")) {
    const auto j = nlohmann::json::parse(line);
    if (j.contains("collect")) collections.push_back(j.at("collect"));
  }
  ASSERT_EQ(collections.size(), 3u);
  EXPECT_EQ(collections[1].at("expert_takeovers"), 0) << collections[1];
  // At probability 1 the expert takes over at the first window boundary (step 32) of every
  // rollout the driver has not stopped by then.
  EXPECT_GE(collections[2].at("expert_takeovers"), 1) << collections[2];
  EXPECT_LE(collections[2].at("expert_takeovers"), 2) << collections[2];
  const auto invocations = nlohmann::json::parse(read_file(out + "/recipe.json")).at("invocations");
  EXPECT_EQ(invocations.back().at("expert_takeover"), nlohmann::json::parse("[0.0, 1.0]"));
}

TEST(ImitationRun, AnEarlierRecipeIsKeptAndABadOneRefused) {
  const RunFiles f = run_files();
  const std::string out = test::scratch_dir("imitation-recipe");
  fs::remove_all(out);
  fs::create_directories(out);
  // A recipe from before the list: one object of options.
  write_file_atomic(out + "/recipe.json", "{\"rounds\": 1, \"lr\": 0.001}\n");
  auto o = small_run(f, out);
  o.rounds = 1;
  ASSERT_EQ(train::run_imitation(o), 0);
  const auto invocations = nlohmann::json::parse(read_file(out + "/recipe.json")).at("invocations");
  ASSERT_EQ(invocations.size(), 2u);
  EXPECT_EQ(invocations[0], nlohmann::json::parse("{\"rounds\": 1, \"lr\": 0.001}"));
  EXPECT_EQ(invocations[1].at("rounds"), 1);

  // A recipe that is not JSON stops the run before it trains, and stays as it was.
  fs::remove_all(out);
  fs::create_directories(out);
  write_file_atomic(out + "/recipe.json", "not json");
  try {
    train::run_imitation(o);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("recipe.json"), std::string::npos) << e.what();
  }
  EXPECT_EQ(read_file(out + "/recipe.json"), "not json");
  EXPECT_FALSE(fs::exists(out + "/checkpoint.gguf"));
}

TEST(ImitationRun, AResumeThatCollectsOtherDataIsRefused) {
  const RunFiles f = run_files();
  const std::string out = test::scratch_dir("imitation-other-data");
  fs::remove_all(out);
  auto o = small_run(f, out);
  o.rounds = 1;
  ASSERT_EQ(train::run_imitation(o), 0);
  // As if the command had stopped after epoch 1 of 2 of round 0, then resumed with fewer frames.
  const auto collect = nlohmann::json::parse(lines(out + "/curve.jsonl")[0]).at("collect");
  const std::string state = nlohmann::json{
      {"round", 0},
      {"epochs_done", 1},
      {"sequences", collect.at("windows").get<int>() +
                        6}}.dump();
  write_file_atomic(out + "/state.json", state);
  const std::string checkpoint = read_file(out + "/checkpoint.gguf");
  o.epochs = 2;
  o.free_space_poses = 2;
  try {
    train::run_imitation(o);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("state.json"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("--free-space-poses"), std::string::npos) << e.what();
  }
  EXPECT_EQ(read_file(out + "/state.json"), state);
  EXPECT_EQ(read_file(out + "/checkpoint.gguf"), checkpoint);
  o.free_space_poses = 3;  // the same data: it resumes
  EXPECT_EQ(train::run_imitation(o), 0);
}

TEST(ImitationRun, BadInputNamesTheProblem) {
  const RunFiles f = run_files();
  auto o = small_run(f, test::scratch_dir("imitation-bad"));
  o.episodes_path = f.train + ".missing";
  expect_refused(o, ".missing");
  o = small_run(f, test::scratch_dir("imitation-bad"));
  o.rounds = 0;
  expect_refused(o, "--rounds");
  // A tower projecting to other widths than the LLM's: the file and both fields.
  o = small_run(f, test::scratch_dir("imitation-bad-pair"));
  o.vision = test::tiny_backbone().vision_path;
  expect_refused(o, o.vision +
                        ": clip.vision.projection_dim: 256 does not match the LLM's "
                        "qwen2.embedding_length 64");
  o = small_run(f, test::scratch_dir("imitation-bad"));
  o.expert_takeover = {0.5, 1.5};
  expect_refused(o, "--expert-takeover value 2 (round 2)");
  o.expert_takeover = {};
  o.warmup_steps = -1;
  expect_refused(o, "--warmup-steps");
  o.warmup_steps = 0;
  o.free_space_metres = 0;
  expect_refused(o, "--free-space-metres");
  o.free_space_metres = 2.5;
  o.expert_noise = 1;  // the expert would never stop
  expect_refused(o, "--expert-noise");
  o.expert_noise = 0;
  o.expert_tolerance = 0.25;
  expect_refused(o, "--expert-tolerance");
  o.expert_tolerance = 0.75;
  o.train_tower_layers = 1;
  expect_refused(o, "--train-tower-layers 1 needs --train-projector");
  o.train_projector = true;
  o.train_tower_layers = 3;
  expect_refused(o, "--train-tower-layers 3, expected 0..2");
}

// --train-projector --train-tower-layers 1: each round writes its vision file (the projector
// and the tower's last layer trained, the rest of the tower as it was), the next round's driver
// and the round's evaluation run it, the trained pair is the last round's; a rerun with other
// settings is refused, and so is the checkpoint by a trainer that keeps the rows fixed.
TEST(ImitationRun, TrainsTheProjectorAndShipsTheRoundsVisionFile) {
  const RunFiles f = run_files();
  const std::string out = test::scratch_dir("imitation-projector");
  fs::remove_all(out);
  auto o = small_run(f, out);
  o.train_projector = true;
  o.train_tower_layers = 1;
  o.free_space_poses = 1;
  ASSERT_EQ(train::run_imitation(o), 0);
  for (const char* name : {"round-0/vision.gguf", "round-1/vision.gguf", "vision.gguf"})
    ASSERT_TRUE(fs::exists(out + "/" + name)) << name;
  EXPECT_EQ(read_file(out + "/vision.gguf"), read_file(out + "/round-1/vision.gguf"));
  EXPECT_FALSE(read_file(out + "/round-0/vision.gguf") == read_file(out + "/round-1/vision.gguf"));
  const model::GgufFile initial(f.backbone.vision_path), trained(out + "/vision.gguf");
  auto tensor_bytes = [](const model::GgufFile& file, const std::string& name) {
    const model::TensorInfo* t = file.find_tensor(name);
    std::vector<uint8_t> bytes(t ? t->bytes : 0);
    if (t) file.read_tensor_data(*t, bytes.data());
    return bytes;
  };
  EXPECT_EQ(tensor_bytes(trained, "v.blk.0.attn_q.weight"),
            tensor_bytes(initial, "v.blk.0.attn_q.weight"));
  EXPECT_NE(tensor_bytes(trained, "v.blk.1.attn_q.weight"),
            tensor_bytes(initial, "v.blk.1.attn_q.weight"));
  EXPECT_NE(tensor_bytes(trained, "mm.0.weight"), tensor_bytes(initial, "mm.0.weight"));
  const auto recipe = nlohmann::json::parse(read_file(out + "/recipe.json"));
  EXPECT_EQ(recipe.at("invocations").back().at("train_projector"), true);
  EXPECT_EQ(recipe.at("invocations").back().at("train_tower_layers"), 1);

  // Asked again without the flag, finished or for one more round: refused, the pair kept.
  const std::string pair = read_file(out + "/vision.gguf") + read_file(out + "/llm.gguf");
  o.train_projector = false;
  o.train_tower_layers = 0;
  for (int rounds : {2, 3}) {
    o.rounds = rounds;
    expect_refused(o, "recipe.json: the run in " + out + " was trained with --train-projector");
  }
  o.train_projector = true;
  o.train_tower_layers = 0;
  o.rounds = 2;
  expect_refused(o, "was trained with --train-tower-layers 1");
  EXPECT_TRUE(read_file(out + "/vision.gguf") + read_file(out + "/llm.gguf") == pair);
  // The checkpoint says so too, to a trainer that keeps the rows fixed.
  train::TrainerOptions frozen;
  frozen.seed = o.seed;
  try {
    train::BackboneTrainer::create(f.backbone.llm_path, frozen)
        ->load_checkpoint(out + "/checkpoint.gguf");
    ADD_FAILURE() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("which this trainer does not train"), std::string::npos)
        << e.what();
  }
}
