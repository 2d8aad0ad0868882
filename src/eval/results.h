// Per-episode results (one JSON line each, StreamVLN's fields first), the run summary, and
// the result-file operations behind `edgevln eval`, `merge` and `compare`.
#pragma once

#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

namespace edgevln::eval {

struct EpisodeResult {
  // StreamVLN's result fields.
  std::string scene_id;
  int64_t episode_id = 0;
  bool success = false;
  double spl = 0;
  bool os = false;  // oracle success
  double ne = 0;
  int steps = 0;
  std::string episode_instruction;
  // EdgeVLN's additions.
  int64_t trajectory_id = 0;
  double tl = 0;
  double ndtw = 0;
  double geodesic_distance = 0;
  bool stop_called = false;
  int collisions = 0;
  std::string agent;
  double wall_s = 0;
  std::vector<int> actions;
};

struct EvalSummary {
  std::string agent;
  int episodes = 0;  // results included
  int expected = 0;  // episodes of the run (shard, limit applied); 0 if unknown
  bool complete = false;
  double success = 0, oracle_success = 0, spl = 0, ne = 0, tl = 0, ndtw = 0,
         steps = 0;                             // means (rates in 0..1)
  std::string ndtw_reference = "ground_truth";  // or "reference_path" when no _gt file was found
};

std::string result_to_json_line(const EpisodeResult& result);  // no trailing newline
EpisodeResult result_from_json(const std::string& line, const std::string& where);

// Reads a results file. A last line without its newline (a run killed mid-write) is
// ignored, and with `repair` cut off the file so appends continue cleanly; a complete line
// that does not parse is an error naming the file and line.
std::vector<EpisodeResult> read_results_file(const std::string& path, bool repair);
// Appends one line and fsyncs it, so a result is either fully on disk or not there.
void append_result_line(const std::string& path, const EpisodeResult& result);

EvalSummary summarize(const std::vector<EpisodeResult>& results, int expected);
std::string summary_to_json(const EvalSummary& summary);
void print_summary_table(std::FILE* out, const EvalSummary& summary);

// All results*.jsonl files in a directory (sorted), or the path itself if it is a file.
std::vector<std::string> result_files_in(const std::string& dir_or_file);

// `edgevln merge DIR...`: the union of the shards' results (an episode found twice is kept
// once, first directory wins, and counted in `duplicates`). With out_dir it also writes
// out_dir/results.jsonl and out_dir/summary.json. With `complete` it first requires the run
// files to name every shard of one split and the results to hold all their episodes, and
// throws (writing nothing) otherwise.
struct MergeReport {
  std::vector<EpisodeResult> results;
  EvalSummary summary;
  int duplicates = 0;
};
MergeReport merge_runs(const std::vector<std::string>& dirs, const std::string& out_dir = "",
                       bool complete = false);
int run_merge_command(const std::vector<std::string>& dirs, const std::string& out_dir = "",
                      bool complete = false);

// `edgevln compare A B`: episodes one run solved and the other did not, how many took the same
// actions, and whether the success rates differ by more than chance.
struct CompareReport {
  std::vector<int64_t> only_a, only_b;  // solved by one run only
  int both = 0, neither = 0, common = 0;
  int same_actions = 0;              // common episodes whose action sequences are identical
  double mcnemar_p = 1;              // exact McNemar test of only_a against only_b
  EvalSummary summary_a, summary_b;  // over the common episodes
};
CompareReport compare_runs(const std::string& a, const std::string& b);
// The same over results already read (an episode id found twice: the first is taken).
CompareReport compare_results(const std::vector<EpisodeResult>& a,
                              const std::vector<EpisodeResult>& b);
int run_compare_command(const std::string& a, const std::string& b);

// Two-sided p-value of the exact McNemar test: under "both runs succeed equally often", each
// episode solved by one run only is the other's with probability 1/2, so the smaller count is
// Binomial(only_a + only_b, 1/2). 1 when no episode is solved by one run only.
double exact_mcnemar_p(int only_a, int only_b);

}  // namespace edgevln::eval
