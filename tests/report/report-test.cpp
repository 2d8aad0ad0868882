// The HTML report over real runs: evaluations of the embedded simulator (with maps), a
// half-written and an empty run, a bench.json, a training curve and rank traces in the formats
// their writers produce. The page must carry the runs' figures, embed the maps byte for byte,
// escape what the files hold and say what is missing instead of failing.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>

#include "bench/report.h"
#include "common/atomic-file.h"
#include "edgevln/edgevln.h"
#include "eval/baseline-agents.h"
#include "eval/episode-generator.h"
#include "eval/evaluator.h"
#include "eval/gzip-file.h"
#include "report/html-report.h"
#include "report/run-reader.h"
#include "serve/request-decoding.h"

namespace edgevln::report {
namespace {

std::string scratch(const std::string& name) {
  const char* t = std::getenv("EDGEVLN_TEST_TMP");
  const std::string dir = std::string(t ? t : "/tmp") + "/report/" + name;
  std::system(("rm -rf '" + dir + "'").c_str());
  eval::make_directories(dir);
  return dir;
}

// The text of the element carrying data-figure="key", or "" when the page has none.
std::string figure(const std::string& html, const std::string& key) {
  const std::string open = "data-figure=\"" + key + "\">";
  const size_t at = html.find(open);
  if (at == std::string::npos) return "";
  const size_t from = at + open.size();
  return html.substr(from, html.find('<', from) - from);
}

class Report : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new std::string(scratch("runs"));
    eval::EpisodesOptions g;
    g.split = "val_unseen";
    g.count = 6;
    g.seed = 3;
    g.out_path = *root_ + "/episodes.json.gz";
    g.progress = false;
    eval::write_episode_files(g);
    for (const char* agent : {"expert", "forward"}) {
      eval::EvalOptions o;
      o.episodes_path = g.out_path;
      o.agent_name = agent;
      o.out_dir = *root_ + "/" + agent;
      o.write_maps = true;
      o.progress = false;
      eval::run_eval(o, eval::baseline_agent_factory(agent, 0));
    }
  }
  static void TearDownTestSuite() { delete root_; }
  static std::string run(const char* name) { return *root_ + "/" + name; }
  static std::string* root_;
};
std::string* Report::root_ = nullptr;

TEST_F(Report, ShowsTheRunsFiguresAndTheComparison) {
  const std::string html = render_report({run("expert"), run("forward")}, {});
  const eval::MergeReport expert = eval::merge_runs({run("expert")});
  const eval::MergeReport forward = eval::merge_runs({run("forward")});
  char sr[32];
  std::snprintf(sr, sizeof sr, "%.2f", 100 * expert.summary.success);
  EXPECT_EQ(figure(html, "run1.sr"), sr);
  EXPECT_EQ(figure(html, "run1.episodes"), "6");
  std::snprintf(sr, sizeof sr, "%.2f", forward.summary.ne);
  EXPECT_EQ(figure(html, "run2.ne"), sr);
  for (const auto& r : expert.results) {
    const std::string key = "run1.episode." + std::to_string(r.episode_id);
    EXPECT_EQ(figure(html, key + ".success"), r.success ? "yes" : "no");
    EXPECT_EQ(figure(html, key + ".steps"), std::to_string(r.steps));
  }
  const eval::CompareReport c = eval::compare_runs(run("expert"), run("forward"));
  EXPECT_EQ(figure(html, "run2.vs_run1.gained"), std::to_string(c.only_b.size()));
  EXPECT_EQ(figure(html, "run2.vs_run1.lost"), std::to_string(c.only_a.size()));
  EXPECT_EQ(figure(html, "run2.vs_run1.common"), "6");
  // Self-contained: nothing is fetched, and the page forbids fetching.
  EXPECT_EQ(html.find("http://"), std::string::npos);
  EXPECT_EQ(html.find("https://"), std::string::npos);
  EXPECT_NE(html.find("default-src 'none'"), std::string::npos);
  EXPECT_NE(html.find("<svg"), std::string::npos);
}

TEST_F(Report, EmbedsEachMapByteForByte) {
  const std::string html = render_report({run("expert")}, {});
  // (std::regex recurses per character: a map's base64 overflows its stack.)
  const std::string prefix = "data:image/png;base64,";
  std::vector<std::string> embedded;
  for (size_t at = html.find(prefix); at != std::string::npos; at = html.find(prefix, at)) {
    at += prefix.size();
    embedded.push_back(serve::decode_base64(html.substr(at, html.find('"', at) - at), "map"));
  }
  const report::Run r = read_run(run("expert"));
  ASSERT_EQ(embedded.size(), r.eval->maps.size());
  ASSERT_EQ(embedded.size(), 6u);
  size_t k = 0;
  for (const auto& [id, path] : r.eval->maps)
    EXPECT_EQ(embedded[k++], eval::read_maybe_gzip(path)) << "episode " << id;
  ReportOptions fewer;
  fewer.max_maps = 2;
  const std::string limited = render_report({run("expert")}, fewer);
  EXPECT_NE(limited.find("4 more maps"), std::string::npos);
}

TEST_F(Report, SaysWhatIsMissingInsteadOfFailing) {
  const std::string half = scratch("half"), empty = scratch("empty");
  write_file_atomic(half + "/run.json", eval::read_maybe_gzip(run("expert") + "/run.json"));
  write_file_atomic(empty + "/run.json", eval::read_maybe_gzip(run("expert") + "/run.json"));
  const std::string lines = eval::read_maybe_gzip(run("expert") + "/results.jsonl");
  // Two finished episodes and a third being written.
  size_t cut = lines.find('\n', lines.find('\n') + 1) + 1;
  write_file_atomic(half + "/results.jsonl", lines.substr(0, cut + 20));
  const std::string html = render_report({half, empty}, {});
  EXPECT_NE(html.find("half-written: 2 of 6 episodes"), std::string::npos);
  EXPECT_NE(html.find("empty run"), std::string::npos);
  EXPECT_EQ(figure(html, "run1.episodes"), "2");
  const std::string nothing = scratch("nothing");
  EXPECT_NE(render_report({nothing}, {}).find("nothing to report"), std::string::npos);
  EXPECT_THROW(render_report({nothing + "/missing"}, {}), Error);
  EXPECT_THROW(render_report({}, {}), Error);
}

TEST_F(Report, EscapesWhatTheFilesHold) {
  const std::string dir = scratch("escape");
  eval::EpisodeResult r;
  r.scene_id = "edgevln/house_1000";
  r.episode_id = 7;
  r.episode_instruction = "Walk to the <script>alert(1)</script> sofa & \"stop\"";
  r.actions = {1, 1, 0};
  eval::append_result_line(dir + "/results.jsonl", r);
  const std::string html = render_report({dir}, {});
  EXPECT_EQ(html.find("<script>alert"), std::string::npos);
  EXPECT_NE(html.find("&lt;script&gt;alert(1)&lt;/script&gt; sofa &amp; &quot;stop&quot;"),
            std::string::npos);
}

TEST_F(Report, ReadsBenchCurvesAndRankTraces) {
  const std::string dir = scratch("bench");
  bench::ConfigSummary s;
  s.config.backbone = {"tiny", "llm.gguf", "vision.gguf"};
  s.steps = 89;
  s.size_bytes = 24000000;
  s.latency[0].steps = 89;
  s.latency[0].total_ms = 3.25;
  s.latency[0].phase_ms[0] = 0.5;
  s.latency[0].phase_ms[1] = 2.5;
  s.latency[0].untimed_ms = 0.25;
  s.latency[1] = s.latency[0];
  bench::BenchInfo info;
  info.frames = "data/bench-episode";
  info.frame_count = 89;
  info.repeats = 1;
  write_file_atomic(dir + "/bench.json", bench::bench_json(info, {s}).dump(2));
  write_file_atomic(dir + "/curve.jsonl",
                    "{\"step\": 500, \"train_loss\": 4.5, \"val_loss\": 5.0, \"val\": "
                    "{\"surface\": {\"accuracy\": 0.8}}}\n{\"step\": 1000, \"train_loss\": 4.0, "
                    "\"val_loss\": 4.9, \"val\": {\"surface\": {\"accuracy\": 0.9}}}\n");
  write_file_atomic(dir + "/ranks.jsonl",
                    "{\"episode_id\": 3, \"success_without_head\": false, \"success\": true, "
                    "\"decision_steps\": [0, 4, 8], \"ranks\": [0.1, 0.5, 0.9], \"targets\": [0, "
                    "0, 1], \"distances\": [6.0, 3.5, 1.0], \"fired_decision\": 2}\n");
  const report::Run r = read_run(dir);
  ASSERT_TRUE(r.bench.has_value());
  ASSERT_EQ(r.latency.size(), 1u);
  EXPECT_DOUBLE_EQ(r.latency[0].categories[0].total_ms, 3.25);
  ASSERT_EQ(r.curves.size(), 1u);
  EXPECT_EQ(r.curves[0].lines.size(), 2u);
  ASSERT_EQ(r.ranks.size(), 1u);
  EXPECT_EQ(r.ranks[0].fired_decision, 2);
  EXPECT_TRUE(r.notes.empty()) << r.notes.front();
  const std::string html = render_report({dir}, {});
  EXPECT_EQ(figure(html, "run1.bench.1.step_ms"), "3.25");
  EXPECT_EQ(figure(html, "run1.latency." + bench::configuration_label(s.config) + ".all.total_ms"),
            "3.250");
  EXPECT_NE(html.find("val.surface.accuracy"), std::string::npos);
  EXPECT_NE(html.find("(corrected)"), std::string::npos);
  EXPECT_NE(html.find("class=\"marker\""), std::string::npos) << "the trigger is marked";
  // A bench file with a field of another type: the run says it cannot be shown, the page is
  // still written.
  nlohmann::json odd = bench::bench_json(info, {s});
  odd["frames"] = 5;
  write_file_atomic(dir + "/bench.json", odd.dump());
  const std::string shown = render_report({dir}, {});
  EXPECT_NE(shown.find("cannot be shown"), std::string::npos);
  EXPECT_NE(shown.find("</html>"), std::string::npos);
  // A bench file of another format is a note, not a crash.
  write_file_atomic(dir + "/bench.json", "{\"format\": \"something-else\"}");
  const report::Run other = read_run(dir);
  EXPECT_FALSE(other.bench.has_value());
  ASSERT_FALSE(other.notes.empty());
  EXPECT_NE(other.notes[0].find("expected edgevln-bench-v1"), std::string::npos);
}

}  // namespace
}  // namespace edgevln::report
