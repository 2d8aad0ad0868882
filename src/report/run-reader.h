// What `edgevln report` reads from a run: a results directory of `eval`/`demo`/`merge`/
// `stop-head replay` (results*.jsonl, summary, run files, maps/, latency*.json), a `bench` output
// (bench.json), a training directory or file (curve.jsonl of train-backbone, train-vision or
// stop-head train) and a stop head's rank traces (`stop-head replay --ranks FILE`). A path may
// be a directory holding any of these or one such file. What cannot be read becomes a note:
// the report says so instead of failing.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "bench/measurement.h"
#include "eval/results.h"

namespace edgevln::report {

struct EvalRun {
  std::vector<eval::EpisodeResult> results;  // by episode id
  eval::EvalSummary summary;                 // expected from the run files (0: unknown)
  int duplicates = 0;                        // episodes found in two result files
  std::map<int64_t, std::string> maps;       // episode id -> maps/<id>.png
};

struct LatencyTable {
  std::string label;  // the bench configuration, or the latency file's name
  std::array<bench::CategoryMeans, bench::kCategoryCount> categories{};
};

struct Curve {
  std::string path;
  std::vector<nlohmann::json> lines;  // one object per curve.jsonl line
};

struct RankTrace {
  int64_t episode_id = 0;
  bool success = false, success_without_head = false;
  std::vector<int> decision_steps;
  std::vector<double> ranks, distances;
  int fired_decision = -1;  // -1: the trigger did not fire
};

struct Run {
  std::string path;
  std::optional<EvalRun> eval;
  std::vector<LatencyTable> latency;
  std::optional<nlohmann::json> bench;  // bench.json as written
  std::vector<Curve> curves;
  std::vector<RankTrace> ranks;
  std::vector<std::string> notes;  // empty or half-written parts, unreadable files
  bool empty() const {
    return !eval && latency.empty() && !bench && curves.empty() && ranks.empty();
  }
};

Run read_run(const std::string& path);

}  // namespace edgevln::report
