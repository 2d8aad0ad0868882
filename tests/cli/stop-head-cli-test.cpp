// The stop heads through the real executable, as a user with their own backbone runs them:
// collect, train, inspect, tune, replay, then eval, run and bench with the head; and the
// clear errors of bad input.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "cli/cli-support.h"
#include "common/atomic-file.h"
#include "eval/results.h"
#include "test-support.h"

using edgevln::test::CliRun;
using edgevln::test::expect_clean_failure;
using edgevln::test::lines_of;
using edgevln::test::run;
namespace fs = std::filesystem;

namespace {

struct Fixture {
  std::string dir, backbone, episodes;
};

// The tiny synthetic backbone answering 4-action chunks, 6 procedural val_unseen episodes.
const Fixture& fixture() {
  static const Fixture f = [] {
    Fixture x;
    const auto files = edgevln::test::tiny_backbone();
    x.dir = edgevln::test::scratch_dir("cli-stop-head");
    x.backbone = " --model " + files.llm_path + " --vision " + files.vision_path +
                 " --constrain --min-chunk 4 --max-chunk 4 --threads 1";
    x.episodes = x.dir + "/val_unseen.json.gz";
    if (!fs::exists(x.episodes)) {
      const CliRun r = run("episodes --split val_unseen --count 6 --seed 1 --out " + x.episodes);
      EXPECT_EQ(r.status, 0) << r.output;
    }
    return x;
  }();
  return f;
}

}  // namespace

TEST(StopHeadCli, CollectTrainTuneReplayThenRunWithTheHead) {
  const Fixture& f = fixture();
  const std::string dir = f.dir + "/pipeline";
  fs::remove_all(dir);
  const std::string camera = " --width 160 --height 120";
  CliRun r = run("stop-head collect" + f.backbone + camera + " --episodes " + f.episodes +
                 " --out " + dir + "/own");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("taps [2,3]"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("6 episodes in"), std::string::npos) << r.output;

  r = run("stop-head train --collection " + dir +
          "/own --kind latte --rollouts all --epochs 3 "
          "--out " +
          dir + "/latte");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("latte trained on"), std::string::npos) << r.output;
  EXPECT_EQ(lines_of(dir + "/latte/curve.jsonl").size(), 3u);
  // A rerun resumes the finished run: nothing to redo, the same head.
  const std::string head = edgevln::read_file(dir + "/latte/head.gguf");
  r = run("stop-head train --collection " + dir +
          "/own --kind latte --rollouts all --epochs 3 "
          "--out " +
          dir + "/latte");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_EQ(edgevln::read_file(dir + "/latte/head.gguf"), head);
  expect_clean_failure(run("stop-head train --collection " + dir +
                           "/own --kind latte --rollouts "
                           "all --epochs 3 --seed 5 --out " +
                           dir + "/latte"),
                       "seed");

  const auto files = edgevln::test::tiny_backbone();
  r = run("inspect " + dir + "/latte/head.gguf " + files.llm_path + " " + files.vision_path);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("kind: latte"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("head fits the backbone"), std::string::npos) << r.output;

  r = run("stop-head tune --head " + dir + "/latte/head.gguf --collection " + dir +
          "/own --thresholds 0.1,0.3 --margins 0,0.05 --min-steps 0,4 --table " + dir +
          "/grid.csv");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("wrote " + dir + "/latte/head.gguf"), std::string::npos) << r.output;
  EXPECT_EQ(lines_of(dir + "/grid.csv").size(), 9u);  // header + 2 x 2 x 2
  r = run("inspect " + dir + "/latte/head.gguf");
  EXPECT_NE(r.output.find("tuned on " + dir + "/own (6 episodes)"), std::string::npos) << r.output;

  r = run("stop-head replay --head " + dir + "/latte/head.gguf --collection " + dir +
          "/own --out " + dir + "/replay");
  ASSERT_EQ(r.status, 0) << r.output;
  // The closed loop with the head takes the replay's actions in every episode.
  r = run("eval --agent driver" + f.backbone + camera + " --stop-head " + dir +
          "/latte/head.gguf --episodes " + f.episodes + " --out " + dir + "/closed");
  ASSERT_EQ(r.status, 0) << r.output;
  r = run("compare " + dir + "/replay " + dir + "/closed");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("same actions in 6 of 6"), std::string::npos) << r.output;
  r = run("stop-head replay --collection " + dir + "/own --out " + dir + "/no-head");
  ASSERT_EQ(r.status, 0) << r.output;
  r = run("compare " + dir + "/closed " + dir + "/no-head");
  EXPECT_NE(r.output.find("stop head (A): corrected"), std::string::npos) << r.output;

  // run: every model call's rank in the step log.
  r = run("run" + f.backbone + " --stop-head " + dir + "/latte/head.gguf --frames " +
          EDGEVLN_BENCH_EPISODE + " --out " + dir + "/steps.jsonl");
  ASSERT_EQ(r.status, 0) << r.output;
  int ranked = 0;
  for (const auto& line : lines_of(dir + "/steps.jsonl")) {
    const auto j = nlohmann::json::parse(line);
    if (!j["generated"].get<bool>()) continue;
    ASSERT_TRUE(j.contains("stop_rank")) << line;
    EXPECT_GE(j["stop_rank"].get<double>(), 0.0);
    EXPECT_LE(j["stop_rank"].get<double>(), 1.0);
    ++ranked;
  }
  EXPECT_GT(ranked, 0);
}

// Training killed with SIGKILL once it has finished an epoch or two, then rerun: the head is the
// uninterrupted run's, byte for byte.
TEST(StopHeadCli, KilledTrainingResumesToTheUninterruptedHead) {
  const Fixture& f = fixture();
  const std::string dir = f.dir + "/kill";
  fs::remove_all(dir);
  ASSERT_EQ(run("stop-head collect" + f.backbone + " --width 160 --height 120 --episodes " +
                f.episodes + " --out " + dir + "/own")
                .status,
            0);
  const std::string train =
      "stop-head train --collection " + dir +
      "/own --kind mlp-hidden --rollouts all --epochs 12 --patience 12 --out ";
  CliRun r = run(train + dir + "/straight");
  ASSERT_EQ(r.status, 0) << r.output;
  for (int trial = 0; trial < 3; ++trial) {
    const std::string out = dir + "/killed-" + std::to_string(trial);
    edgevln::test::kill_when(
        {"stop-head", "train", "--collection", dir + "/own", "--kind", "mlp-hidden", "--rollouts",
         "all", "--epochs", "12", "--patience", "12", "--out", out},
        [&] { return lines_of(out + "/curve.jsonl").size() >= static_cast<size_t>(1 + trial); });
    r = run(train + out);
    ASSERT_EQ(r.status, 0) << r.output;
    EXPECT_EQ(edgevln::read_file(out + "/head.gguf"),
              edgevln::read_file(dir + "/straight/head.gguf"))
        << "killed after " << 1 + trial << " epochs";
    EXPECT_EQ(lines_of(out + "/curve.jsonl").size(),
              lines_of(dir + "/straight/curve.jsonl").size());
  }
}

TEST(StopHeadCli, BenchTimesEachHeadAsItsOwnPhase) {
  const Fixture& f = fixture();
  const auto files = edgevln::test::tiny_backbone();
  const std::string dir = f.dir + "/bench";
  fs::remove_all(dir);
  const CliRun r = run("bench --model " + files.llm_path + " --vision " + files.vision_path +
                       " --constrain --min-chunk 4 --max-chunk 4 --threads 1 --stop-head "
                       "off,latte,mlp-film --repeats 1 --max-frames 12 --idle-seconds 0 --out " +
                       dir);
  ASSERT_EQ(r.status, 0) << r.output;
  const auto bench = nlohmann::json::parse(edgevln::read_file(dir + "/bench.json"));
  ASSERT_EQ(bench["configs"].size(), 3u) << bench.dump(1);
  for (const auto& c : bench["configs"]) {
    const double head_ms = c["latency"]["generation"]["phases_ms"]["stop_head"].get<double>();
    if (c["stop_head"] == "off")
      EXPECT_EQ(head_ms, 0.0) << c.dump(1);
    else
      EXPECT_GT(head_ms, 0.0) << c.dump(1);
  }
}

TEST(StopHeadCli, BadInputGetsAClearError) {
  const Fixture& f = fixture();
  const std::string dir = f.dir + "/bad";
  fs::create_directories(dir);
  expect_clean_failure(run("stop-head train --collection " + dir + " --kind nope --out " + dir),
                       "--kind: found 'nope', expected mlp-vision");
  expect_clean_failure(
      run("stop-head train --collection " + dir + "/absent --kind latte --out " + dir),
      "cannot open the collection directory");
  expect_clean_failure(run("stop-head collect" + f.backbone + " --stop-head x.gguf --episodes " +
                           f.episodes + " --out " + dir + "/c"),
                       "a collection runs the backbone without a head");
  expect_clean_failure(run("stop-head collect" + f.backbone + " --source teacher --episodes " +
                           f.episodes + " --out " + dir + "/c"),
                       "--source: found 'teacher'");
  // A head for another backbone width.
  CliRun r = run("stop-head init --kind mlp-hidden --shape streamvln-8b --out " + dir + "/8b.gguf");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("(15.73 MB as F32)"), std::string::npos) << r.output;
  expect_clean_failure(run("eval --agent driver" + f.backbone + " --stop-head " + dir +
                           "/8b.gguf --episodes " + f.episodes + " --out " + dir + "/e"),
                       "8b.gguf: edgevln.stop_head.hidden_width: found 3584, expected 256");
  expect_clean_failure(
      run("eval --agent driver" + f.backbone + " --stop-threshold 0.5 --episodes " + f.episodes +
          " --out " + dir + "/e"),
      "given without --stop-head");
  // A file that is not a head.
  edgevln::write_file_atomic(dir + "/junk.gguf", std::string(100, 'x'));
  expect_clean_failure(run("stop-head tune --head " + dir + "/junk.gguf --collection " + dir),
                       "junk.gguf: not a GGUF file");
}
