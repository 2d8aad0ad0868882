// A full disk: eval, record, stop-head collect and train-vision write into a small tmpfs the
// test fills, fail with an error that names the file and says there is no space, leave what
// they wrote before whole, and resume to the uninterrupted run's results once space is freed.
// As root the test mounts the tmpfs itself; otherwise it reruns itself as root of a user and
// mount namespace (unshare -rm), and skips, saying why, when neither works.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <sstream>

#include "eval/episode-io.h"
#include "eval/results.h"
#include "faults/faults-support.h"
#include "stop/collection-file.h"

using namespace edgevln::test::faults;
using edgevln::read_file;
using edgevln::test::CliRun;
using edgevln::test::run;
using edgevln::test::scratch_dir;

namespace {

constexpr const char* kInNamespace = "EDGEVLN_FAULTS_IN_NAMESPACE";
constexpr uint64_t kPage = 4096;

std::string current_test() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  return std::string(info->test_suite_name()) + "." + info->name();
}

// "" when `disk` is mounted here; otherwise the test has been run in a user namespace (or
// cannot be), and the reason to give GTEST_SKIP or the namespace's outcome is returned.
std::string mounted_or_elsewhere(const SmallDisk& disk, bool* passed_elsewhere) {
  *passed_elsewhere = false;
  if (disk.mounted()) return "";
  if (std::getenv(kInNamespace)) return disk.error() + ", even in a user namespace";
  std::error_code ec;
  const std::string self = fs::read_symlink("/proc/self/exe", ec).string();
  const std::string command = std::string(kInNamespace) + "=1 unshare -rm " + self +
                              " --gtest_filter=" + current_test() + " 2>&1";
  FILE* pipe = popen(command.c_str(), "r");
  std::string output;
  char buffer[4096];
  for (size_t n; (n = fread(buffer, 1, sizeof buffer, pipe)) > 0;) output.append(buffer, n);
  const int status = pclose(pipe);
  std::printf("%s", output.c_str());
  if (output.find("[  PASSED  ] 1 test") != std::string::npos && status == 0) {
    *passed_elsewhere = true;
    return "passed in a user namespace (unshare -rm)";
  }
  if (output.find("[  FAILED  ]") != std::string::npos) {
    ADD_FAILURE() << "failed in a user namespace (unshare -rm)";
    *passed_elsewhere = true;  // nothing left to run here
    return "failed in a user namespace";
  }
  const size_t skipped = output.find("Skipped\n");
  const std::string why =
      skipped == std::string::npos
          ? output.substr(0, 300)
          : output.substr(skipped + 8, output.find('\n', skipped + 8) - (skipped + 8));
  return disk.error() + " (not root), and `unshare -rm` did not run the test: " + why;
}

#define REQUIRE_SMALL_DISK(disk)                                    \
  do {                                                              \
    bool elsewhere = false;                                         \
    const std::string why = mounted_or_elsewhere(disk, &elsewhere); \
    if (elsewhere) return;                                          \
    if (!why.empty()) GTEST_SKIP() << why;                          \
  } while (0)

// Exit status 1 and an "error: " line naming a file under `dir` and ENOSPC's text.
void expect_no_space_error(const CliRun& r, const std::string& dir) {
  EXPECT_EQ(r.status, 1) << r.output;
  const size_t at = r.output.find("error: ");
  ASSERT_NE(at, std::string::npos) << r.output;
  const std::string line = r.output.substr(at, r.output.find('\n', at) - at);
  EXPECT_NE(line.find(dir + "/"), std::string::npos) << "the error names no file: " << line;
  EXPECT_NE(line.find("No space left on device"), std::string::npos)
      << "the error does not say the disk is full: " << line;
  std::printf("full disk: %s\n", line.c_str());
}

uint64_t pages(uint64_t bytes) {
  return (bytes + kPage - 1) / kPage * kPage;
}

}  // namespace

// eval on a disk with no room at all (the run file), then on one with room for a few results.
TEST(FullDisk, EvalFailsClearlyKeepsItsResultsAndResumes) {
  const Inputs& in = inputs();
  const std::string dir = scratch_dir(std::string(kScratch) + "/full-disk-eval");
  SmallDisk disk(dir + "/disk", 1 << 20);
  REQUIRE_SMALL_DISK(disk);
  const auto args = [&](const std::string& out) {
    return "eval --agent expert --episodes " + in.val + " --out " + out;
  };
  fs::remove_all(dir + "/reference");
  const CliRun ref = run(args(dir + "/reference"));
  ASSERT_EQ(ref.status, 0) << ref.output;
  const auto want = json_lines(dir + "/reference/results.jsonl", {"wall_s"});

  const std::string out = dir + "/disk/eval";
  disk.fill("filler", 0);
  CliRun r = run(args(out));
  expect_no_space_error(r, out);
  EXPECT_NE(r.output.find(out + "/run.json"), std::string::npos) << r.output;
  EXPECT_EQ(files_under(out), std::set<std::string>()) << "a failed run left files";

  // Room for the run file and one page of results: some episodes, then no space.
  fs::remove(dir + "/disk/filler");
  disk.fill("filler", 2 * kPage);
  r = run(args(out));
  expect_no_space_error(r, out);
  EXPECT_NE(r.output.find(out + "/results.jsonl"), std::string::npos) << r.output;
  const auto kept = edgevln::eval::read_results_file(out + "/results.jsonl", false);
  EXPECT_GE(kept.size(), 1u);
  EXPECT_LT(kept.size(), want.size());
  EXPECT_EQ(whole_files_problem(out, [](const std::string& f) { return f == "results.jsonl"; }),
            "");
  EXPECT_EQ(temporaries_under(out), std::set<std::string>());
  std::printf("full disk: eval kept %zu of %zu episodes\n", kept.size(), want.size());

  fs::remove(dir + "/disk/filler");
  r = run(args(out));
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_EQ(json_lines(out + "/results.jsonl", {"wall_s"}), want);
  expect_same_bytes(dir + "/reference/run.json", out + "/run.json");
  expect_same_bytes(dir + "/reference/summary.json", out + "/summary.json");
}

// record on a disk with room for a few frames.
TEST(FullDisk, RecordFailsClearlyKeepsItsFramesAndRerunsWhole) {
  const Inputs& in = inputs();
  const std::string dir = scratch_dir(std::string(kScratch) + "/full-disk-record");
  SmallDisk disk(dir + "/disk", 4 << 20);
  REQUIRE_SMALL_DISK(disk);
  const auto id = edgevln::eval::read_episodes(in.val).episodes.at(0).episode_id;
  const auto args = [&](const std::string& out) {
    return "record --episodes " + in.val + " --episode-id " + std::to_string(id) +
           " --width 320 --height 240 --out " + out;
  };
  fs::remove_all(dir + "/reference");
  const CliRun ref = run(args(dir + "/reference"));
  ASSERT_EQ(ref.status, 0) << ref.output;
  const uint64_t frame = edgevln::file_size(dir + "/reference/frames/000000.png");

  const std::string out = dir + "/disk/record";
  disk.fill("filler", 4 * pages(frame));
  CliRun r = run(args(out));
  expect_no_space_error(r, out);
  EXPECT_EQ(whole_files_problem(out, [](const std::string&) { return false; }), "");
  EXPECT_EQ(temporaries_under(out), std::set<std::string>());
  int frames = 0;
  for (const auto& f : files_under(out)) {
    expect_same_bytes(dir + "/reference/" + f, out + "/" + f);
    frames += f.rfind("frames/", 0) == 0;
  }
  EXPECT_GE(frames, 1);
  EXPECT_FALSE(fs::exists(out + "/meta.json")) << "an unfinished recording looks finished";
  std::printf("full disk: record kept %d frames\n", frames);

  fs::remove(dir + "/disk/filler");
  r = run(args(out));
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_EQ(files_under(out), files_under(dir + "/reference"));
  for (const auto& f : files_under(dir + "/reference"))
    expect_same_bytes(dir + "/reference/" + f, out + "/" + f);
}

// stop-head collect on a disk with room for about one and a half episodes.
TEST(FullDisk, StopHeadCollectFailsClearlyKeepsItsEpisodesAndResumes) {
  const Inputs& in = inputs();
  const std::string dir = scratch_dir(std::string(kScratch) + "/full-disk-collect");
  SmallDisk disk(dir + "/disk", 8 << 20);
  REQUIRE_SMALL_DISK(disk);
  const auto args = [&](const std::string& out) {
    return "stop-head collect --model " + in.micro + "/llm.gguf --vision " + in.micro +
           "/vision.gguf --constrain --min-chunk 4 --max-chunk 4 --threads 1 --width 160 "
           "--height 120 --limit 3 --episodes " +
           in.val + " --out " + out;
  };
  fs::remove_all(dir + "/reference");
  const CliRun ref = run(args(dir + "/reference"));
  ASSERT_EQ(ref.status, 0) << ref.output;
  const auto want = json_lines(dir + "/reference/episodes.jsonl", {"result.wall_s"});
  ASSERT_EQ(want.size(), 3u);
  const uint64_t episode = (edgevln::file_size(dir + "/reference/features.f32") +
                            edgevln::file_size(dir + "/reference/episodes.jsonl")) /
                           3;

  const std::string out = dir + "/disk/collect";
  disk.fill("filler", kPage + pages(episode * 3 / 2));
  CliRun r = run(args(out));
  expect_no_space_error(r, out);
  EXPECT_EQ(whole_files_problem(out, [](const std::string& f) { return f == "episodes.jsonl"; }),
            "");
  size_t kept = 0;
  try {
    const edgevln::stop::Collection collection({out});
    kept = collection.episodes().size();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "the collection a full disk left does not open: " << e.what();
  }
  EXPECT_GE(kept, 1u);
  EXPECT_LT(kept, want.size());
  std::printf("full disk: stop-head collect kept %zu of %zu episodes\n", kept, want.size());

  fs::remove(dir + "/disk/filler");
  r = run(args(out));
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_EQ(json_lines(out + "/episodes.jsonl", {"result.wall_s"}), want);
  expect_same_bytes(dir + "/reference/features.f32", out + "/features.f32");
  expect_same_bytes(dir + "/reference/collection.json", out + "/collection.json");
}

// train-vision on a disk with room for its first checkpoint and little else.
TEST(FullDisk, TrainVisionFailsClearlyKeepsItsCheckpointAndResumes) {
  const Inputs& in = inputs();
  const std::string dir = scratch_dir(std::string(kScratch) + "/full-disk-train-vision");
  SmallDisk disk(dir + "/disk", 64 << 20);
  REQUIRE_SMALL_DISK(disk);
  const auto args = [&](const std::string& out) {
    return "train-vision --init " + in.micro + "/vision.gguf --episodes " + in.train + " --val " +
           in.val_few +
           " --steps 20 --batch 2 --val-poses 3 --eval-every 10 --checkpoint-every 5 "
           "--threads 1 --out " +
           out;
  };
  fs::remove_all(dir + "/reference");
  const CliRun ref = run(args(dir + "/reference"));
  ASSERT_EQ(ref.status, 0) << ref.output;
  const uint64_t checkpoint = edgevln::file_size(dir + "/reference/checkpoint.gguf");

  const std::string out = dir + "/disk/train";
  disk.fill("filler", kPage + pages(checkpoint) + kPage);
  CliRun r = run(args(out));
  expect_no_space_error(r, out);
  EXPECT_EQ(whole_files_problem(out, [](const std::string& f) { return f == "curve.jsonl"; }), "");
  EXPECT_EQ(temporaries_under(out), std::set<std::string>());
  ASSERT_TRUE(fs::exists(out + "/checkpoint.gguf")) << "no checkpoint was kept";
  const edgevln::model::GgufFile saved(out + "/checkpoint.gguf");
  std::printf("full disk: train-vision kept the checkpoint of step %lld\n",
              static_cast<long long>(saved.get_integer("edgevln.checkpoint.step")));

  fs::remove(dir + "/disk/filler");
  r = run(args(out));
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_EQ(json_lines(out + "/curve.jsonl", {"seconds"}),
            json_lines(dir + "/reference/curve.jsonl", {"seconds"}));
  for (const char* f : {"vision.gguf", "checkpoint.gguf", "train-run.json"})
    expect_same_bytes(dir + "/reference/" + f, out + "/" + f);
}
