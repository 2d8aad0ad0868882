// kill -9 at random moments: eval (the expert, and the driver), record, stop-head collect,
// train-backbone and train-vision, each in trials of one to three kills (delays from a seeded
// generator spread over the uninterrupted run's time), then rerun to the end: the results equal
// the uninterrupted run's, and what a kill leaves is whole at every kill.
#include <gtest/gtest.h>

#include <algorithm>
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

// fault_tests runs 20 trials of the commands that take about a second and fewer of the three
// that take several (eval --agent driver, stop-head collect, train-backbone); faults_heavy
// (EDGEVLN_FAULTS_HEAVY, label heavy) runs 20 of those three only.
#ifdef EDGEVLN_FAULTS_HEAVY
constexpr bool kHeavy = true;
#else
constexpr bool kHeavy = false;
#endif
constexpr int kTrials = 20;
constexpr int kDriverEvalTrials = kHeavy ? 20 : 5;
constexpr int kCollectTrials = kHeavy ? 20 : 5;
constexpr int kBackboneTrials = kHeavy ? 20 : 3;

#define SKIP_IN_HEAVY() \
  if (kHeavy) GTEST_SKIP() << "fault_tests runs it"

// Complete lines in `out`'s `file`.
int complete_lines(const std::string& out, const std::string& file) {
  if (!fs::exists(out + "/" + file)) return 0;
  const std::string text = read_file(out + "/" + file);
  return static_cast<int>(std::count(text.begin(), text.end(), '\n'));
}

// The JSON lines of `out`'s `file` (without `drop`) must be a prefix of the reference's.
std::string prefix_problem(const std::string& reference, const std::string& out,
                           const std::string& file, const std::vector<std::string>& drop) {
  if (!fs::exists(out + "/" + file)) return "";
  const auto want = json_lines(reference + "/" + file, drop);
  // A torn tail (appended files only; whole_files_problem checked which) is not a line yet.
  std::vector<json> have;
  const std::string text = read_file(out + "/" + file);
  const std::string complete = text.substr(0, text.empty() ? 0 : text.rfind('\n') + 1);
  for (size_t start = 0; start < complete.size();) {
    const size_t end = complete.find('\n', start);
    have.push_back(without(json::parse(complete.substr(start, end - start)), drop));
    start = end + 1;
  }
  if (have.size() > want.size())
    return file + ": " + std::to_string(have.size()) + " lines, the uninterrupted run has " +
           std::to_string(want.size());
  for (size_t i = 0; i < have.size(); ++i)
    if (have[i] != want[i])
      return file + ":" + std::to_string(i + 1) + ": " + have[i].dump().substr(0, 200) +
             ", the uninterrupted run has " + want[i].dump().substr(0, 200);
  return "";
}

// A file a kill left that the uninterrupted run also writes once, never changed: when present
// it must be the reference's, byte for byte.
std::string same_if_present(const std::string& reference, const std::string& out,
                            const std::string& file) {
  if (!fs::exists(out + "/" + file)) return "";
  if (read_file(out + "/" + file) != read_file(reference + "/" + file))
    return file + ": differs from the uninterrupted run's";
  return "";
}

std::string first_problem(std::initializer_list<std::string> problems) {
  for (const auto& p : problems)
    if (!p.empty()) return p;
  return "";
}

bool ends_with(const std::string& s, const std::string& tail) {
  return s.size() >= tail.size() && s.compare(s.size() - tail.size(), tail.size(), tail) == 0;
}

std::vector<std::string> words(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string w; in >> w;) out.push_back(w);
  return out;
}

}  // namespace

// eval of 24 episodes by the expert, with maps: results.jsonl is appended per episode; run.json,
// summary.json and the maps are replaced whole.
TEST(KillNine, EvalResumesToTheUninterruptedResults) {
  SKIP_IN_HEAVY();
  const Inputs& in = inputs();
  FaultCommand c;
  c.args = [&](const std::string& out) {
    return words("eval --agent expert --maps --episodes " + in.val24 + " --out " + out);
  };
  c.done = [](const std::string& out) { return complete_lines(out, "results.jsonl"); };
  c.after_kill = [&](const std::string& out) {
    const std::string reference = fs::path(out).parent_path().string() + "/reference";
    std::string p =
        whole_files_problem(out, [](const std::string& f) { return f.rfind("results", 0) == 0; });
    if (!p.empty()) return p;
    std::set<int64_t> ids;
    for (const auto& r : edgevln::eval::read_results_file(out + "/results.jsonl", false))
      if (!ids.insert(r.episode_id).second)
        return "results.jsonl: episode " + std::to_string(r.episode_id) + " twice";
    std::vector<std::string> checks = {prefix_problem(reference, out, "results.jsonl", {"wall_s"}),
                                       same_if_present(reference, out, "run.json"),
                                       same_if_present(reference, out, "summary.json")};
    for (const auto& f : files_under(out))
      if (f.rfind("maps/", 0) == 0 && !is_temporary(f))
        checks.push_back(same_if_present(reference, out, f));
    for (const auto& x : checks)
      if (!x.empty()) return x;
    return std::string();
  };
  c.compare = [](const std::string& reference, const std::string& out) {
    EXPECT_EQ(json_lines(out + "/results.jsonl", {"wall_s"}),
              json_lines(reference + "/results.jsonl", {"wall_s"}));
    for (const auto& f : files_under(reference))
      if (f != "results.jsonl") expect_same_bytes(reference + "/" + f, out + "/" + f);
  };
  EXPECT_GE(kill_trials("eval", c, 20261222, kTrials).kills, kTrials);
}

// eval --agent driver: the shipped model with its stop head, as the demo runs it; latency.json
// is rewritten at the end with the steps of the episodes that invocation ran, so it is only
// checked to be whole.
TEST(KillNine, DriverEvalResumesToTheUninterruptedResults) {
  const Inputs& in = inputs();
  const std::string model = EDGEVLN_REFERENCE_MODEL;
  FaultCommand c;
  c.args = [&](const std::string& out) {
    return words("eval --agent driver --model " + model + "/llm.gguf --vision " + model +
                 "/vision.gguf --stop-head " + model +
                 "/latte.gguf --threads 1 --width 160 --height 120 --limit 3 --episodes " + in.val +
                 " --out " + out);
  };
  c.done = [](const std::string& out) { return complete_lines(out, "results.jsonl"); };
  c.after_kill = [&](const std::string& out) {
    const std::string reference = fs::path(out).parent_path().string() + "/reference";
    const std::string p =
        whole_files_problem(out, [](const std::string& f) { return f.rfind("results", 0) == 0; });
    if (!p.empty()) return p;
    return first_problem({prefix_problem(reference, out, "results.jsonl", {"wall_s"}),
                          same_if_present(reference, out, "run.json"),
                          same_if_present(reference, out, "summary.json")});
  };
  c.compare = [](const std::string& reference, const std::string& out) {
    EXPECT_EQ(json_lines(out + "/results.jsonl", {"wall_s"}),
              json_lines(reference + "/results.jsonl", {"wall_s"}));
    expect_same_bytes(reference + "/run.json", out + "/run.json");
    expect_same_bytes(reference + "/summary.json", out + "/summary.json");
  };
  EXPECT_GE(kill_trials("eval-driver", c, 20261227, kDriverEvalTrials).kills, kDriverEvalTrials);
}

// record rewrites the frame directory; every file is replaced whole, meta.json last.
TEST(KillNine, RecordResumesToTheUninterruptedFrames) {
  SKIP_IN_HEAVY();
  const Inputs& in = inputs();
  const auto id = edgevln::eval::read_episodes(in.val).episodes.at(0).episode_id;
  FaultCommand c;
  c.args = [&](const std::string& out) {
    return words("record --episodes " + in.val + " --episode-id " + std::to_string(id) +
                 " --width 160 --height 120 --out " + out);
  };
  c.done = [](const std::string& out) {
    int files = 0;
    for (const auto& f : files_under(out)) files += !is_temporary(f);
    return files;
  };
  c.after_kill = [&](const std::string& out) {
    const std::string reference = fs::path(out).parent_path().string() + "/reference";
    const std::string p = whole_files_problem(out, [](const std::string&) { return false; });
    if (!p.empty()) return p;
    for (const auto& f : files_under(out))
      if (!is_temporary(f)) {
        const std::string q = same_if_present(reference, out, f);
        if (!q.empty()) return q;
      }
    return std::string();
  };
  c.compare = [](const std::string& reference, const std::string& out) {
    for (const auto& f : files_under(reference))
      expect_same_bytes(reference + "/" + f, out + "/" + f);
  };
  EXPECT_GE(kill_trials("record", c, 20261223, kTrials).kills, kTrials);
}

// stop-head collect appends features, then the line that indexes them, per episode.
TEST(KillNine, StopHeadCollectResumesToTheUninterruptedCollection) {
  const Inputs& in = inputs();
  FaultCommand c;
  c.args = [&](const std::string& out) {
    return words("stop-head collect --model " + in.micro + "/llm.gguf --vision " + in.micro +
                 "/vision.gguf --constrain --min-chunk 4 --max-chunk 4 --threads 1 --width 160 "
                 "--height 120 --limit 2 --episodes " +
                 in.val + " --out " + out);
  };
  c.done = [](const std::string& out) { return complete_lines(out, "episodes.jsonl"); };
  c.after_kill = [&](const std::string& out) {
    const std::string reference = fs::path(out).parent_path().string() + "/reference";
    const std::string p =
        whole_files_problem(out, [](const std::string& f) { return f.rfind("episodes", 0) == 0; });
    if (!p.empty()) return p;
    const std::string q =
        first_problem({prefix_problem(reference, out, "episodes.jsonl", {"result.wall_s"}),
                       same_if_present(reference, out, "collection.json")});
    if (!q.empty()) return q;
    if (!fs::exists(out + "/episodes.jsonl")) return std::string();
    try {
      const edgevln::stop::Collection collection({out});
      // The features it indexes are the uninterrupted run's.
      size_t floats = 0;
      for (const auto& e : collection.episodes())
        floats = e.offset + collection.meta().llm_width +
                 e.decisions() * static_cast<size_t>(collection.meta().decision_width());
      const std::string have = read_file(out + "/features.f32").substr(0, floats * 4);
      if (have != read_file(reference + "/features.f32").substr(0, floats * 4))
        return std::string(
            "features.f32: the indexed features differ from the uninterrupted run's");
    } catch (const std::exception& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  c.compare = [](const std::string& reference, const std::string& out) {
    EXPECT_EQ(json_lines(out + "/episodes.jsonl", {"result.wall_s"}),
              json_lines(reference + "/episodes.jsonl", {"result.wall_s"}));
    expect_same_bytes(reference + "/features.f32", out + "/features.f32");
    expect_same_bytes(reference + "/collection.json", out + "/collection.json");
  };
  EXPECT_GE(kill_trials("stop-head-collect", c, 20261224, kCollectTrials).kills, kCollectTrials);
}

// train-backbone: two rounds (two epochs, then one) on the micro pair; per epoch a curve line,
// a checkpoint and state.json, per round an export and a closed-loop evaluation.
std::vector<std::string> train_backbone_args(const std::string& out) {
  const Inputs& in = inputs();
  return words("train-backbone --init " + in.micro + "/llm.gguf --vision " + in.micro +
               "/vision.gguf --episodes " + in.train + " --val " + in.val_one +
               " --val-count 1 --expert-episodes 1 --on-policy-episodes 1 --rollout-steps 20 "
               "--rounds 2 --epochs 2 --on-policy-epochs 1 --free-space-poses 1 "
               "--threads 1 --out " +
               out);
}

void expect_train_backbone_reference(const std::string& reference, const std::string& out) {
  EXPECT_EQ(json_lines(out + "/curve.jsonl", {"wall_s"}),
            json_lines(reference + "/curve.jsonl", {"wall_s"}));
  for (const auto& f : files_under(reference)) {
    if (ends_with(f, "results.jsonl"))
      EXPECT_EQ(json_lines(out + "/" + f, {"wall_s"}), json_lines(reference + "/" + f, {"wall_s"}))
          << f;
    else if (f != "curve.jsonl" && f != "recipe.json")
      expect_same_bytes(reference + "/" + f, out + "/" + f);
  }
  // recipe.json has an entry per command that started training, each with the same options;
  // one killed before it finished stays unfinished.
  const json recipe = json::parse(read_file(out + "/recipe.json"));
  ASSERT_TRUE(recipe.contains("invocations")) << recipe.dump();
  json want = json::parse(read_file(reference + "/recipe.json"))["invocations"].back();
  for (json have : recipe["invocations"]) {
    for (json* j : {&want, &have})
      for (const char* key : {"wall_s", "resumed_from", "finished"}) j->erase(key);
    EXPECT_EQ(have, want);
  }
}

// The two moments random kills rarely hit, made on purpose: epoch k's checkpoint saved and
// state.json not yet moved on, after the first epoch (no state.json yet) and after the second
// (state.json of the first). Each is made from a run killed as soon as state.json recorded
// epoch k, with state.json put back to what it was before.
void expect_resumes_between_checkpoint_and_state(const std::string& reference) {
  const std::string dir = fs::path(reference).parent_path().string();
  const auto kill_at_epoch = [&](const std::string& out, int epochs) {
    fs::remove_all(out);
    edgevln::test::kill_when(train_backbone_args(out), [&] {
      try {
        const json state = json::parse(read_file(out + "/state.json"));
        return state.value("round", -1) == 0 && state.value("epochs_done", 0) >= epochs;
      } catch (const std::exception&) {
        return false;  // not written yet
      }
    });
  };
  const std::string first = dir + "/after-epoch-1", second = dir + "/after-epoch-2";
  kill_at_epoch(first, 1);
  kill_at_epoch(second, 2);
  ASSERT_EQ(json::parse(read_file(first + "/state.json")).value("epochs_done", 0), 1);
  ASSERT_EQ(json::parse(read_file(second + "/state.json")).value("epochs_done", 0), 2);
  fs::copy_file(first + "/state.json", second + "/state.json",
                fs::copy_options::overwrite_existing);
  fs::remove(first + "/state.json");
  for (const std::string& out : {first, second}) {
    const CliRun done = run(command_line(train_backbone_args(out)));
    ASSERT_EQ(done.status, 0) << done.output;
    SCOPED_TRACE(out);
    expect_train_backbone_reference(reference, out);
    if (!::testing::Test::HasFailure()) fs::remove_all(out);
  }
}

// Random kills, then the two moments made on purpose.
TEST(KillNine, TrainBackboneResumesToTheUninterruptedModel) {
  FaultCommand c;
  c.args = train_backbone_args;
  c.done = [](const std::string& out) { return complete_lines(out, "curve.jsonl"); };
  const auto appended = [](const std::string& f) { return ends_with(f, "val/results.jsonl"); };
  c.after_kill = [&](const std::string& out) {
    const std::string reference = fs::path(out).parent_path().string() + "/reference";
    const std::string p = whole_files_problem(out, appended);
    if (!p.empty()) return p;
    std::vector<std::string> checks = {prefix_problem(reference, out, "curve.jsonl", {"wall_s"})};
    for (const auto& f : files_under(out)) {
      if (is_temporary(f)) continue;
      if (ends_with(f, "llm.gguf") || f == "vision.gguf" || ends_with(f, "val/run.json") ||
          ends_with(f, "val/summary.json"))
        checks.push_back(same_if_present(reference, out, f));
      if (ends_with(f, "val/results.jsonl"))
        checks.push_back(prefix_problem(reference, out, f, {"wall_s"}));
    }
    for (const auto& x : checks)
      if (!x.empty()) return x;
    return std::string();
  };
  c.compare = expect_train_backbone_reference;
  EXPECT_GE(kill_trials("train-backbone", c, 20261225, kBackboneTrials).kills, kBackboneTrials);
  if (!HasFailure())
    expect_resumes_between_checkpoint_and_state(
        scratch_dir(std::string(kScratch) + "/train-backbone/reference"));
}

// train-vision: a checkpoint every 5 steps, an evaluation (curve line, vision.gguf) every 10.
TEST(KillNine, TrainVisionResumesToTheUninterruptedFiles) {
  SKIP_IN_HEAVY();
  const Inputs& in = inputs();
  FaultCommand c;
  c.args = [&](const std::string& out) {
    return words("train-vision --init " + in.micro + "/vision.gguf --episodes " + in.train +
                 " --val " + in.val_few +
                 " --steps 40 --batch 4 --val-poses 3 --eval-every 10 --checkpoint-every 5 "
                 "--threads 1 --out " +
                 out);
  };
  c.done = [](const std::string& out) { return complete_lines(out, "curve.jsonl"); };
  c.after_kill = [&](const std::string& out) {
    const std::string reference = fs::path(out).parent_path().string() + "/reference";
    const std::string p =
        whole_files_problem(out, [](const std::string& f) { return f == "curve.jsonl"; });
    if (!p.empty()) return p;
    return first_problem({prefix_problem(reference, out, "curve.jsonl", {"seconds"}),
                          same_if_present(reference, out, "train-run.json")});
  };
  c.compare = [](const std::string& reference, const std::string& out) {
    EXPECT_EQ(json_lines(out + "/curve.jsonl", {"seconds"}),
              json_lines(reference + "/curve.jsonl", {"seconds"}));
    for (const char* f : {"vision.gguf", "checkpoint.gguf", "train-run.json"})
      expect_same_bytes(reference + "/" + f, out + "/" + f);
  };
  EXPECT_GE(kill_trials("train-vision", c, 20261226, kTrials).kills, kTrials);
}
