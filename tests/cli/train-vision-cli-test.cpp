// `edgevln train-vision` through the real executable: a run, its file read by inspect, a probe,
// a run killed with SIGKILL and resumed to the uninterrupted run's files, and bad input.
#include <gtest/gtest.h>

#include <filesystem>

#include "cli/cli-support.h"
#include "common/atomic-file.h"
#include "test-support.h"

using edgevln::test::CliRun;
using edgevln::test::expect_clean_failure;
using edgevln::test::lines_of;
using edgevln::test::run;
namespace fs = std::filesystem;

namespace {

struct Fixture {
  std::string dir, vision, llm, train, val;
};

// The micro tower in F32 and a few procedural train and val_unseen episodes.
const Fixture& fixture() {
  static const Fixture f = [] {
    Fixture x;
    x.dir = edgevln::test::scratch_dir("cli-train-vision");
    const CliRun s = run("synth --preset micro --weight-type f32 --ffn-type f32 --seed 4 --out " +
                         x.dir + "/micro");
    EXPECT_EQ(s.status, 0) << s.output;
    x.vision = x.dir + "/micro/vision.gguf";
    x.llm = x.dir + "/micro/llm.gguf";
    x.train = x.dir + "/train.json.gz";
    x.val = x.dir + "/val_unseen.json.gz";
    for (const auto& [split, path] :
         {std::pair{"train", x.train}, std::pair{"val_unseen", x.val}}) {
      const CliRun r =
          run(std::string("episodes --split ") + split + " --count 3 --seed 2 --out " + path);
      EXPECT_EQ(r.status, 0) << r.output;
    }
    return x;
  }();
  return f;
}

std::vector<std::string> arguments(const Fixture& f, const std::string& out) {
  return {"train-vision",
          "--init",
          f.vision,
          "--episodes",
          f.train,
          "--val",
          f.val,
          "--steps",
          "40",
          "--batch",
          "4",
          "--val-poses",
          "3",
          "--eval-every",
          "10",
          "--checkpoint-every",
          "5",
          "--threads",
          "1",
          "--out",
          out};
}

std::string command_line(const std::vector<std::string>& words) {
  std::string line;
  for (const auto& w : words) line += w + " ";
  return line;
}

}  // namespace

TEST(TrainVisionCli, TrainsAFileInspectReadsAndProbesIt) {
  const Fixture& f = fixture();
  const std::string out = f.dir + "/run";
  fs::remove_all(out);
  CliRun r = run(command_line(arguments(f, out)));
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("surface"), std::string::npos) << r.output;
  EXPECT_EQ(lines_of(out + "/curve.jsonl").size(), 4u);
  r = run("inspect " + out + "/vision.gguf " + f.llm);
  EXPECT_EQ(r.status, 0) << r.output;
  // A probe fits heads only and leaves no vision file.
  r = run("train-vision --init " + out + "/vision.gguf --episodes " + f.train + " --val " + f.val +
          " --train heads --steps 5 --batch 4 --val-poses 3 --threads 1 --out " + out + "-probe");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("place"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(out + "-probe/vision.gguf"));
}

// Killed with SIGKILL after one, two and three evaluations, then rerun: the vision file and the
// checkpoint are the uninterrupted run's, byte for byte.
TEST(TrainVisionCli, KilledTrainingResumesToTheUninterruptedFiles) {
  const Fixture& f = fixture();
  const std::string straight = f.dir + "/straight";
  fs::remove_all(straight);
  CliRun r = run(command_line(arguments(f, straight)));
  ASSERT_EQ(r.status, 0) << r.output;
  for (size_t trial = 0; trial < 3; ++trial) {
    const std::string out = f.dir + "/killed-" + std::to_string(trial);
    fs::remove_all(out);
    edgevln::test::kill_when(arguments(f, out),
                             [&] { return lines_of(out + "/curve.jsonl").size() >= 1 + trial; });
    r = run(command_line(arguments(f, out)));
    ASSERT_EQ(r.status, 0) << r.output;
    EXPECT_EQ(edgevln::read_file(out + "/vision.gguf"),
              edgevln::read_file(straight + "/vision.gguf"))
        << "killed after " << 1 + trial << " evaluations";
    EXPECT_EQ(edgevln::read_file(out + "/checkpoint.gguf"),
              edgevln::read_file(straight + "/checkpoint.gguf"));
    EXPECT_EQ(lines_of(out + "/curve.jsonl").size(), lines_of(straight + "/curve.jsonl").size());
  }
}

TEST(TrainVisionCli, BadInputGetsAClearError) {
  const Fixture& f = fixture();
  const std::string out = f.dir + "/bad";
  fs::remove_all(out);
  const std::string rest = " --episodes " + f.train + " --val " + f.val + " --steps 2 --batch 2 " +
                           "--val-poses 2 --threads 1 --out " + out;
  expect_clean_failure(run("train-vision --init " + f.dir + "/missing.gguf" + rest),
                       f.dir + "/missing.gguf");
  // An LLM file where the tower should be: the file and the key it lacks.
  expect_clean_failure(run("train-vision --init " + f.llm + rest), f.llm);
  EXPECT_FALSE(fs::exists(out + "/train-run.json")) << "a failed start wrote its settings";
  // A corrupt checkpoint: named, and left as it was.
  fs::create_directories(out);
  edgevln::write_file_atomic(out + "/checkpoint.gguf", "GGUF but not really");
  expect_clean_failure(run("train-vision --init " + f.vision + rest), out + "/checkpoint.gguf");
  EXPECT_EQ(edgevln::read_file(out + "/checkpoint.gguf"), "GGUF but not really");
  // Episodes the simulator cannot render.
  fs::remove_all(out);
  expect_clean_failure(run("train-vision --init " + f.vision + " --episodes " + f.dir +
                           "/none.json.gz --val " + f.val + " --steps 2 --out " + out),
                       f.dir + "/none.json.gz");
}
