#include "report/run-reader.h"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "common/file-kind.h"
#include "common/strings.h"
#include "edgevln/edgevln.h"
#include "eval/gzip-file.h"

namespace edgevln::report {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// Complete lines only: a last line without its newline is a write in progress.
std::vector<json> read_json_lines(const std::string& path, std::vector<std::string>* notes) {
  std::istringstream in(eval::read_maybe_gzip(path));
  std::vector<json> out;
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    if (in.eof()) {
      if (!line.empty()) notes->push_back(path + ": last line incomplete (a run still writing?)");
      break;
    }
    if (line.empty()) continue;
    try {
      out.push_back(json::parse(line));
    } catch (const json::exception& e) {
      notes->push_back(path + ": line " + std::to_string(number) + " is not JSON (" + e.what() +
                       ")");
    }
  }
  return out;
}

void read_eval(const std::string& dir, Run* run) {
  eval::MergeReport merged;
  try {
    merged = eval::merge_runs({dir});
  } catch (const std::exception& e) {
    run->notes.push_back(std::string("results: ") + e.what());
    return;
  }
  EvalRun e;
  e.results = std::move(merged.results);
  e.summary = merged.summary;
  e.duplicates = merged.duplicates;
  if (e.summary.expected > 0 && e.summary.episodes < e.summary.expected)
    run->notes.push_back("half-written: " + std::to_string(e.summary.episodes) + " of " +
                         std::to_string(e.summary.expected) +
                         " episodes have results (the run is unfinished or still running)");
  if (e.duplicates > 0)
    run->notes.push_back(std::to_string(e.duplicates) +
                         " episode(s) appear in more than one results file; the first is shown");
  if (fs::is_directory(dir + "/maps"))
    for (const eval::EpisodeResult& r : e.results) {
      const std::string map = dir + "/maps/" + std::to_string(r.episode_id) + ".png";
      if (fs::is_regular_file(map)) e.maps[r.episode_id] = map;
    }
  run->eval = std::move(e);
}

void read_latency_file(const std::string& path, Run* run) {
  try {
    const json j = json::parse(eval::read_maybe_gzip(path));
    LatencyTable t;
    t.label = fs::path(path).filename().string();
    for (size_t c = 0; c < bench::kCategoryCount; ++c)
      t.categories[c] = bench::category_from_json(j.at("latency").at(bench::kCategoryNames[c]));
    run->latency.push_back(t);
  } catch (const std::exception& e) {
    run->notes.push_back(path + ": unreadable latency file (" + e.what() + ")");
  }
}

void read_bench(const std::string& path, Run* run) {
  try {
    json j = json::parse(eval::read_maybe_gzip(path));
    if (j.value("format", "") != "edgevln-bench-v1")
      throw Error("format \"" + j.value("format", "") + "\", expected edgevln-bench-v1");
    for (const json& c : j.at("configs")) {
      LatencyTable t;
      t.label = c.at("config").get<std::string>();
      for (size_t k = 0; k < bench::kCategoryCount; ++k)
        t.categories[k] = bench::category_from_json(c.at("latency").at(bench::kCategoryNames[k]));
      run->latency.push_back(t);
    }
    run->bench = std::move(j);
  } catch (const std::exception& e) {
    run->notes.push_back(path + ": unreadable bench file (" + e.what() + ")");
  }
}

void read_curve(const std::string& path, Run* run) {
  Curve c;
  c.path = path;
  c.lines = read_json_lines(path, &run->notes);
  if (c.lines.empty())
    run->notes.push_back(path + ": no evaluation recorded yet");
  else
    run->curves.push_back(std::move(c));
}

void read_ranks(const std::string& path, const std::vector<json>& lines, Run* run) {
  for (const json& l : lines) try {
      RankTrace t;
      t.episode_id = l.at("episode_id").get<int64_t>();
      t.success = l.at("success").get<bool>();
      t.success_without_head = l.at("success_without_head").get<bool>();
      t.decision_steps = l.at("decision_steps").get<std::vector<int>>();
      t.ranks = l.at("ranks").get<std::vector<double>>();
      t.distances = l.at("distances").get<std::vector<double>>();
      t.fired_decision = l.at("fired_decision").get<int>();
      run->ranks.push_back(std::move(t));
    } catch (const json::exception& e) {
      run->notes.push_back(path + ": a rank trace without its fields (" + e.what() + ")");
    }
}

bool first_line_has(const std::vector<json>& lines, const char* key) {
  return !lines.empty() && lines.front().is_object() && lines.front().contains(key);
}

}  // namespace

Run read_run(const std::string& path) {
  Run run;
  run.path = path;
  std::error_code ec;
  if (fs::is_directory(path, ec)) {
    std::vector<std::string> names;
    for (const auto& entry : fs::directory_iterator(path, ec))
      if (entry.is_regular_file(ec)) names.push_back(entry.path().filename().string());
    std::sort(names.begin(), names.end());
    bool results = false, run_file = false;
    for (const std::string& name : names) {
      const std::string file = path + "/" + name;
      results |= starts_with(name, "results") && ends_with(name, ".jsonl");
      run_file |= starts_with(name, "run") && ends_with(name, ".json");
      if (starts_with(name, "latency") && ends_with(name, ".json")) read_latency_file(file, &run);
      if (name == "bench.json") read_bench(file, &run);
      try {
        if (name == "curve.jsonl") read_curve(file, &run);
        if (starts_with(name, "ranks") && ends_with(name, ".jsonl"))
          read_ranks(file, read_json_lines(file, &run.notes), &run);
      } catch (const std::exception& e) {
        run.notes.push_back(file + ": unreadable (" + e.what() + ")");
      }
    }
    if (results)
      read_eval(path, &run);
    else if (run_file)
      run.notes.push_back(
          "empty run: a run file but no results yet (not started, or killed "
          "before its first episode ended)");
  } else if (fs::is_regular_file(path, ec)) {
    const std::string name = fs::path(path).filename().string();
    if (ends_with(name, ".json")) {
      if (starts_with(name, "latency"))
        read_latency_file(path, &run);
      else
        read_bench(path, &run);
    } else {
      std::vector<json> lines;
      try {
        lines = read_json_lines(path, &run.notes);
      } catch (const std::exception& e) {
        run.notes.push_back(path + ": unreadable (" + e.what() + ")");
      }
      if (first_line_has(lines, "ranks"))
        read_ranks(path, lines, &run);
      else if (first_line_has(lines, "episode_id"))
        read_eval(path, &run);
      else if (!lines.empty())
        read_curve(path, &run);
      else if (run.notes.empty())
        run.notes.push_back(path + ": empty file");
    }
  } else {
    require_regular_input(path);  // a FIFO or device: say what it is
    throw Error(path + ": no such run directory or file");
  }
  if (run.empty() && run.notes.empty())
    run.notes.push_back(
        "nothing to report: no results, bench.json, curve.jsonl, latency or "
        "rank files here");
  return run;
}

}  // namespace edgevln::report
