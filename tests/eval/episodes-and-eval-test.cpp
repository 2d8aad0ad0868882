#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <set>
#include <thread>

#include "eval/baseline-agents.h"
#include "eval/episode-generator.h"
#include "eval/episode-io.h"
#include "eval/evaluator.h"
#include "eval/gzip-file.h"
#include "eval/instruction-generator.h"
#include "eval/recorder.h"
#include "eval/results.h"
#include "eval/shard.h"
#include "sim/scene.h"

namespace edgevln::eval {
namespace {

std::string scratch_dir(const std::string& name) {
  const char* t = std::getenv("EDGEVLN_TEST_TMP");
  const std::string dir = std::string(t ? t : "/tmp") + "/eval-run/" + name;
  std::system(("rm -rf '" + dir + "'").c_str());
  make_directories(dir);
  return dir;
}

class Episodes : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(scratch_dir("episodes"));
    EpisodesOptions o;
    o.split = "val_unseen";
    o.count = 12;
    o.seed = 5;
    o.out_path = *dir_ + "/val_unseen.json.gz";
    o.progress = false;
    report_ = new EpisodesReport(write_episode_files(o));
  }
  static void TearDownTestSuite() {
    delete dir_;
    delete report_;
  }
  static std::string path() { return *dir_ + "/val_unseen.json.gz"; }
  static EvalOptions options(const std::string& out) {
    EvalOptions o;
    o.episodes_path = path();
    o.out_dir = out;
    o.progress = false;
    return o;
  }
  static std::string* dir_;
  static EpisodesReport* report_;
};
std::string* Episodes::dir_ = nullptr;
EpisodesReport* Episodes::report_ = nullptr;

TEST_F(Episodes, FilesLookLikeR2R) {
  const EpisodeSet set = read_episodes(path());
  const GroundTruthMap gt = read_ground_truth(ground_truth_path_for(path()));
  ASSERT_EQ(set.episodes.size(), 12u);
  EXPECT_EQ(report_->trajectories, 4);
  std::set<std::string> scenes;
  double words = 0;
  for (const Episode& e : set.episodes) {
    scenes.insert(e.scene_id);
    EXPECT_GE(e.geodesic_distance, 5.0);
    EXPECT_LE(e.geodesic_distance, 20.0);
    EXPECT_EQ(e.goal_radius, 3.0);
    EXPECT_GE(e.reference_path.size(), 2u);
    const int w = word_count(e.instruction_text);
    EXPECT_GE(w, 8) << e.instruction_text;
    EXPECT_LE(w, 60) << e.instruction_text;
    words += w;
    ASSERT_EQ(gt.count(e.episode_id), 1u);
    const GroundTruth& g = gt.at(e.episode_id);
    ASSERT_FALSE(g.actions.empty());
    EXPECT_EQ(g.actions.back(), 0);
    int forward = 0;
    for (int a : g.actions) forward += a == 1;
    EXPECT_EQ(g.forward_steps, forward);
    EXPECT_EQ(g.locations.size(), g.actions.size());  // start + one per non-STOP action
  }
  EXPECT_GE(words / 12, 18.0);
  EXPECT_LE(words / 12, 38.0);
  for (const std::string& s : scenes) {
    int n = 0;
    // val_unseen houses are 1000-1010, never train's 0-60.
    ASSERT_TRUE(sim::parse_house_scene_id(s, &n));
    EXPECT_GE(n, 1000);
  }
  // Same options, same files.
  EpisodesOptions o;
  o.split = "val_unseen";
  o.count = 12;
  o.seed = 5;
  o.progress = false;
  GroundTruthMap gt2;
  const EpisodeSet again = generate_episodes(o, &gt2);
  EXPECT_EQ(again.episodes[7].instruction_text, set.episodes[7].instruction_text);
  EXPECT_EQ(again.episodes[7].start_position, set.episodes[7].start_position);
}

TEST_F(Episodes, ExpertSolvesNearlyAll) {
  const EvalSummary s =
      run_eval(options(scratch_dir("expert")), baseline_agent_factory("expert", 0));
  EXPECT_EQ(s.episodes, 12);
  EXPECT_TRUE(s.complete);
  EXPECT_GE(s.success, 0.9);
  EXPECT_GT(s.spl, 0.85);
  EXPECT_GT(s.ndtw, 0.9);
}

// Half a turn of tolerance zigzags along straight legs (a single ← or → between ↑s); three
// quarters of a turn steers straighter and still arrives.
TEST_F(Episodes, AMoreTolerantExpertZigzagsLessAndStillArrives) {
  auto single_turns = [](const std::string& results) {
    int count = 0;
    for (const EpisodeResult& r : read_results_file(results, false))
      for (size_t i = 1; i + 1 < r.actions.size(); ++i)
        count += r.actions[i] >= 2 && r.actions[i - 1] == 1 && r.actions[i + 1] == 1;
    return count;
  };
  const std::string close_dir = scratch_dir("expert-half-turn");
  const EvalSummary close = run_eval(options(close_dir), [] { return make_expert_agent(); });
  sim::FollowerConfig straighter;
  straighter.tolerance_turns = 0.75;
  const std::string straight_dir = scratch_dir("expert-three-quarters");
  const EvalSummary straight =
      run_eval(options(straight_dir), baseline_agent_factory("expert", 0, straighter));
  EXPECT_GE(straight.success, 0.9);
  EXPECT_GT(straight.spl, 0.85);
  const int zigzags = single_turns(close_dir + "/results.jsonl");
  const int fewer = single_turns(straight_dir + "/results.jsonl");
  std::printf("single turns between forward steps: %d at half a turn, %d at three quarters\n",
              zigzags, fewer);
  EXPECT_LT(fewer * 2, zigzags);
  sim::FollowerConfig wavering;
  wavering.tolerance_turns = 0.25;  // would turn back and forth
  EXPECT_THROW(baseline_agent_factory("expert", 0, wavering), Error);
}

TEST_F(Episodes, RandomAndForwardRarelySucceed) {
  const EvalSummary r =
      run_eval(options(scratch_dir("random")), baseline_agent_factory("random", 1));
  EXPECT_EQ(r.episodes, 12);
  EXPECT_LE(r.success, 0.35);
  EvalOptions o = options(scratch_dir("forward"));
  o.agent_name = "forward";
  const EvalSummary f = run_eval(o, baseline_agent_factory("forward", 0));
  EXPECT_LE(f.success, 0.35);
}

std::set<int64_t> ids_in(const std::string& results) {
  std::set<int64_t> ids;
  for (const EpisodeResult& r : read_results_file(results, false)) {
    EXPECT_TRUE(ids.insert(r.episode_id).second) << "duplicate episode " << r.episode_id;
  }
  return ids;
}

TEST_F(Episodes, ResumesAfterATruncatedLine) {
  const std::string dir = scratch_dir("resume");
  EvalOptions o = options(dir);
  run_eval(o, baseline_agent_factory("expert", 0));
  // Simulate a crash mid-write: keep 5 lines and half of the 6th.
  const std::string file = dir + "/results.jsonl";
  std::string text = read_maybe_gzip(file);
  size_t pos = 0;
  for (int k = 0; k < 5; ++k) pos = text.find('\n', pos) + 1;
  const size_t sixth = text.find('\n', pos);
  text = text.substr(0, pos + (sixth - pos) / 2);
  std::ofstream(file, std::ios::trunc) << text;
  EXPECT_EQ(read_results_file(file, false).size(), 5u);
  const EvalSummary s = run_eval(o, baseline_agent_factory("expert", 0));
  EXPECT_EQ(s.episodes, 12);
  EXPECT_EQ(ids_in(file).size(), 12u);
  // A rerun of a finished run does nothing; a rerun with other arguments is refused.
  EXPECT_EQ(run_eval(o, baseline_agent_factory("expert", 0)).episodes, 12);
  EXPECT_EQ(ids_in(file).size(), 12u);
  EvalOptions other = o;
  other.agent_name = "random";
  EXPECT_THROW(run_eval(other, baseline_agent_factory("random", 0)), Error);
}

// An expert that asks for rendered frames, so that episodes take long enough to be killed.
class RenderingExpert : public Agent {
 public:
  RenderingExpert() : inner_(make_expert_agent()) {}
  void reset(const EpisodeContext& c) override { inner_->reset(c); }
  Action act(const Observation& o) override {
    EXPECT_EQ(o.rgb.width, 320);
    return inner_->act(o);
  }

 private:
  std::unique_ptr<Agent> inner_;
};

TEST_F(Episodes, SurvivesKillMinusNine) {
  const std::string dir = scratch_dir("kill9");
  EvalOptions o = options(dir);
  o.camera.width = 320;
  o.camera.height = 240;
  const AgentFactory factory = [] { return std::unique_ptr<Agent>(new RenderingExpert()); };
  const std::string file = dir + "/results.jsonl";
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    try {
      run_eval(o, factory);
    } catch (...) {
    }
    _exit(0);
  }
  // Kill it once a few episodes are on disk (or after 20 s at most).
  const auto t0 = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() - t0 < std::chrono::seconds(20)) {
    if (file_exists(file) && read_results_file(file, false).size() >= 2) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(37));
  kill(child, SIGKILL);
  int status = 0;
  waitpid(child, &status, 0);
  const size_t before = read_results_file(file, false).size();
  EXPECT_LT(before, 12u) << "the child finished before it was killed; the test proves less";
  const EvalSummary s = run_eval(o, factory);
  EXPECT_EQ(s.episodes, 12);
  EXPECT_EQ(ids_in(file).size(), 12u);
}

TEST_F(Episodes, ShardsCoverEverythingOnceAndMerge) {
  int i = -1, n = -1;
  parse_shard("1/3", &i, &n);
  EXPECT_EQ(i, 1);
  EXPECT_EQ(n, 3);
  EXPECT_THROW(parse_shard("3/3", &i, &n), Error);
  EXPECT_THROW(parse_shard("a/3", &i, &n), Error);
  std::vector<int> seen(100, 0);
  const std::vector<std::string> scenes(100, "edgevln/house_1000");
  for (int s = 0; s < 7; ++s)
    for (size_t k : shard_positions(scenes, s, 7, ShardBy::episode, 0)) {
      EXPECT_EQ(k % 7, static_cast<size_t>(s));
      ++seen[k];
    }
  for (int c : seen) EXPECT_EQ(c, 1);

  std::vector<std::string> dirs;
  std::set<int64_t> all;
  const std::string shared = scratch_dir("shards");
  for (int s = 0; s < 3; ++s) {
    EvalOptions o = options(s == 2 ? shared : scratch_dir("shard" + std::to_string(s)));
    o.shard_index = s;
    o.shard_count = 3;
    if (s != 2) dirs.push_back(o.out_dir);
    const EvalSummary sum = run_eval(o, baseline_agent_factory("expert", 0));
    EXPECT_EQ(sum.episodes, 4);
    for (int64_t id : ids_in(o.out_dir + "/results-shard-" + std::to_string(s) + "-of-3.jsonl"))
      EXPECT_TRUE(all.insert(id).second) << "episode " << id << " in two shards";
  }
  dirs.push_back(shared);
  EXPECT_EQ(all.size(), 12u);
  const std::string merged = scratch_dir("merged");
  const MergeReport m = merge_runs(dirs, merged);
  EXPECT_EQ(m.results.size(), 12u);
  EXPECT_EQ(m.duplicates, 0);
  EXPECT_EQ(m.summary.expected, 12);
  EXPECT_TRUE(m.summary.complete);
  // Compare the expert with the forward agent: the expert solves episodes the other did not.
  EvalOptions f = options(scratch_dir("cmp-forward"));
  f.agent_name = "forward";
  run_eval(f, baseline_agent_factory("forward", 0));
  const CompareReport c = compare_runs(merged, f.out_dir);
  EXPECT_EQ(c.common, 12);
  EXPECT_GE(c.only_a.size(), 8u);
  EXPECT_EQ(static_cast<size_t>(c.both + c.neither) + c.only_a.size() + c.only_b.size(), 12u);
  EXPECT_LT(c.same_actions, 12);
  EXPECT_DOUBLE_EQ(c.mcnemar_p, exact_mcnemar_p(static_cast<int>(c.only_a.size()),
                                                static_cast<int>(c.only_b.size())));
  EXPECT_LT(c.mcnemar_p, 0.05);
  // The merged shards against the unsharded run of the same agent: every episode alike.
  EvalOptions whole = options(scratch_dir("cmp-whole"));
  run_eval(whole, baseline_agent_factory("expert", 0));
  const CompareReport same = compare_runs(merged, whole.out_dir);
  EXPECT_EQ(same.same_actions, 12);
  EXPECT_TRUE(same.only_a.empty() && same.only_b.empty());
  EXPECT_EQ(same.mcnemar_p, 1);
}

TEST(Shards, ByScenePutsEachSceneInOneShardAndBalancesTheCounts) {
  // 11 scenes of 1-9 episodes, interleaved as a real file may hold them.
  std::vector<std::string> scenes;
  for (int round = 0; round < 9; ++round)
    for (int s = 0; s < 11; ++s)
      if (round < 1 + (s * 7) % 9) scenes.push_back("edgevln/house_" + std::to_string(1000 + s));
  std::vector<int> owner(scenes.size(), -1);
  std::vector<size_t> sizes;
  for (int shard = 0; shard < 4; ++shard) {
    const auto mine = shard_positions(scenes, shard, 4, ShardBy::scene, 0);
    EXPECT_TRUE(std::is_sorted(mine.begin(), mine.end())) << "a shard keeps file order";
    for (size_t k : mine) {
      EXPECT_EQ(owner[k], -1) << "position " << k << " in two shards";
      owner[k] = shard;
    }
    sizes.push_back(mine.size());
    const auto limited = shard_positions(scenes, shard, 4, ShardBy::scene, 2);
    EXPECT_EQ(limited, std::vector<size_t>(mine.begin(), mine.begin() + 2));
  }
  std::map<std::string, std::set<int>> shards_of_scene;
  for (size_t k = 0; k < scenes.size(); ++k) {
    EXPECT_GE(owner[k], 0) << "position " << k << " in no shard";
    shards_of_scene[scenes[k]].insert(owner[k]);
  }
  for (const auto& [scene, shards] : shards_of_scene)
    EXPECT_EQ(shards.size(), 1u) << scene << " is split";
  // Greedy by size: no shard exceeds another by more than the largest scene (9 episodes).
  EXPECT_LE(
      *std::max_element(sizes.begin(), sizes.end()) - *std::min_element(sizes.begin(), sizes.end()),
      9u);
  // More shards than scenes: the extra shards are empty, not an error.
  EXPECT_TRUE(shard_positions({"a", "a", "b"}, 2, 3, ShardBy::scene, 0).empty());
  EXPECT_THROW(shard_positions(scenes, 4, 4, ShardBy::scene, 0), Error);
  EXPECT_EQ(parse_shard_by("scene"), ShardBy::scene);
  EXPECT_THROW(parse_shard_by("house"), Error);
}

TEST(Shards, AutoReadsSlurmsEnvironment) {
  const auto env = [](std::map<std::string, std::string> vars) {
    return [vars](const char* name) -> const char* {
      const auto it = vars.find(name);
      return it == vars.end() ? nullptr : it->second.c_str();
    };
  };
  int i = -1, n = -1;
  parse_shard("auto", &i, &n, env({{"SLURM_ARRAY_TASK_ID", "2"}, {"SLURM_ARRAY_TASK_COUNT", "4"}}));
  EXPECT_EQ(std::make_pair(i, n), std::make_pair(2, 4));
  // A task resubmitted alone sees a count of 1; auto/N keeps it one of N.
  parse_shard("auto/4", &i, &n,
              env({{"SLURM_ARRAY_TASK_ID", "3"}, {"SLURM_ARRAY_TASK_COUNT", "1"}}));
  EXPECT_EQ(std::make_pair(i, n), std::make_pair(3, 4));
  parse_shard("auto", &i, &n, env({{"SLURM_PROCID", "1"}, {"SLURM_NTASKS", "3"}}));
  EXPECT_EQ(std::make_pair(i, n), std::make_pair(1, 3));
  // The array's variables win over srun's inside an array task.
  parse_shard("auto", &i, &n,
              env({{"SLURM_ARRAY_TASK_ID", "0"},
                   {"SLURM_ARRAY_TASK_COUNT", "2"},
                   {"SLURM_PROCID", "5"},
                   {"SLURM_NTASKS", "8"}}));
  EXPECT_EQ(std::make_pair(i, n), std::make_pair(0, 2));
  const auto message = [&](const std::string& text, std::map<std::string, std::string> vars) {
    try {
      parse_shard(text, &i, &n, env(vars));
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_NE(message("auto", {}).find("no Slurm task"), std::string::npos);
  EXPECT_NE(message("auto", {{"SLURM_PROCID", "0"}}).find("give --shard auto/N"),
            std::string::npos);
  EXPECT_NE(message("auto", {{"SLURM_ARRAY_TASK_ID", "4"}, {"SLURM_ARRAY_TASK_COUNT", "4"}})
                .find("number array tasks from 0"),
            std::string::npos);
  EXPECT_NE(message("auto", {{"SLURM_ARRAY_TASK_ID", "x1"}}).find("expected a whole number"),
            std::string::npos);
  EXPECT_NE(message("auto/0", {{"SLURM_ARRAY_TASK_ID", "0"}}).find("auto/N"), std::string::npos);
  for (const char* bad : {"3/3", "a/3", "1/", "/3", "-1/3", "1/3/4", ""})
    EXPECT_NE(message(bad, {}).find("expected i/N"), std::string::npos) << bad;
}

TEST_F(Episodes, MergeCompleteRefusesAMissingOrUnfinishedShard) {
  const std::string dir = scratch_dir("complete");
  for (int s : {0, 2}) {
    EvalOptions o = options(dir);
    o.shard_index = s;
    o.shard_count = 3;
    run_eval(o, baseline_agent_factory("forward", 0));
  }
  const auto refusal = [&](const std::string& out) {
    try {
      merge_runs({dir}, out, true);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  const std::string out = dir + "/merged";
  EXPECT_NE(refusal(out).find("shard 1/3 has no run file"), std::string::npos);
  EXPECT_FALSE(file_exists(out + "/results.jsonl")) << "a refused merge writes nothing";
  EvalOptions o = options(dir);
  o.shard_index = 1;
  o.shard_count = 3;
  run_eval(o, baseline_agent_factory("forward", 0));
  // Cut shard 1 back to one finished episode: its run file expects four.
  const std::string shard1 = dir + "/results-shard-1-of-3.jsonl";
  const std::string text = read_maybe_gzip(shard1);
  write_maybe_gzip(shard1, text.substr(0, text.find('\n') + 1));
  EXPECT_NE(refusal(out).find("9 of 12 episodes have results"), std::string::npos);
  EXPECT_FALSE(file_exists(out + "/results.jsonl"));
  run_eval(o, baseline_agent_factory("forward", 0));  // resumes the shard
  EXPECT_EQ(merge_runs({dir}, out, true).results.size(), 12u);
  EXPECT_TRUE(file_exists(out + "/results.jsonl"));
  // Two splits of the same episodes in one directory are not one run.
  EvalOptions other = options(dir);
  other.shard_index = 0;
  other.shard_count = 2;
  run_eval(other, baseline_agent_factory("forward", 0));
  EXPECT_NE(refusal("").find("two different splits"), std::string::npos);
}

TEST_F(Episodes, AResumeWithAnotherShardingIsRefused) {
  const std::string dir = scratch_dir("resharded");
  EvalOptions o = options(dir);
  o.shard_count = 2;
  o.shard_by = ShardBy::scene;
  run_eval(o, baseline_agent_factory("forward", 0));
  o.shard_by = ShardBy::episode;  // the default, which the run file does not record
  try {
    run_eval(o, baseline_agent_factory("forward", 0));
    FAIL() << "a scene-sharded directory was resumed by episode";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("shard_by = \"scene\", which this run does not have"),
              std::string::npos)
        << e.what();
  }
}

TEST(CompareRuns, ExactMcNemarIsTheTwoSidedBinomialTail) {
  EXPECT_EQ(exact_mcnemar_p(0, 0), 1);
  EXPECT_DOUBLE_EQ(exact_mcnemar_p(10, 0), 2.0 / 1024);  // 2 * 0.5^10
  // n = 11, k = 3: 2 * (1 + 11 + 55 + 165) / 2048
  EXPECT_NEAR(exact_mcnemar_p(8, 3), 464.0 / 2048, 1e-12);
  EXPECT_NEAR(exact_mcnemar_p(3, 8), 464.0 / 2048, 1e-12);
  EXPECT_EQ(exact_mcnemar_p(5, 5), 1);  // capped: the two tails overlap at the middle
  // Large counts stay finite: 50 against 25 gives 2 * sum_{i <= 25} C(75, i) / 2^75, which
  // Python's exact integers (math.comb) put at 0.0052282430.
  EXPECT_NEAR(exact_mcnemar_p(50, 25), 0.0052282430, 1e-9);
}

TEST_F(Episodes, MapsAndRecording) {
  EvalOptions o = options(scratch_dir("maps"));
  o.limit = 2;
  o.write_maps = true;
  run_eval(o, baseline_agent_factory("expert", 0));
  const EpisodeSet set = read_episodes(path());
  EXPECT_TRUE(
      file_exists(o.out_dir + "/maps/" + std::to_string(set.episodes[0].episode_id) + ".png"));
  EXPECT_FALSE(
      file_exists(o.out_dir + "/maps/" + std::to_string(set.episodes[2].episode_id) + ".png"));

  RecordOptions r;
  r.episodes_path = path();
  r.episode_id = set.episodes[1].episode_id;
  r.out_dir = scratch_dir("record");
  r.camera.width = 64;
  r.camera.height = 48;
  const RecordReport rep = record_episode(r);
  EXPECT_TRUE(rep.result.success);
  EXPECT_GT(rep.frames, 10);
  const std::string last = std::to_string(rep.frames - 1);
  char name[32];
  std::snprintf(name, sizeof name, "%06d.png", rep.frames - 1);
  EXPECT_TRUE(file_exists(r.out_dir + "/frames/" + name));
  EXPECT_TRUE(file_exists(r.out_dir + "/depth/" + name));
  EXPECT_TRUE(file_exists(r.out_dir + "/meta.json"));
  const std::string poses = read_maybe_gzip(r.out_dir + "/poses.jsonl");
  EXPECT_EQ(static_cast<int>(std::count(poses.begin(), poses.end(), '\n')), rep.frames);
  // The depth PNG is 16-bit greyscale.
  const std::string png = read_maybe_gzip(r.out_dir + "/depth/000000.png");
  ASSERT_GT(png.size(), 26u);
  EXPECT_EQ(static_cast<unsigned char>(png[24]), 16);  // bit depth
  EXPECT_EQ(static_cast<unsigned char>(png[25]), 0);   // greyscale
  // Recording twice gives the same bytes.
  RecordOptions r2 = r;
  r2.out_dir = scratch_dir("record2");
  record_episode(r2);
  EXPECT_EQ(read_maybe_gzip(r2.out_dir + "/frames/000003.png"),
            read_maybe_gzip(r.out_dir + "/frames/000003.png"));
}

}  // namespace
}  // namespace edgevln::eval
