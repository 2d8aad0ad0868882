#include "eval/results.h"

#include <dirent.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <set>

#include "common/append-file.h"
#include "common/file-kind.h"
#include "common/strings.h"
#include "edgevln/edgevln.h"
#include "eval/gzip-file.h"
#include "eval/shard.h"

namespace edgevln::eval {
namespace {

using nlohmann::json;

double finite_or(double v, double fallback) {
  return std::isfinite(v) ? v : fallback;
}

std::string read_plain(const std::string& path) {
  require_regular_input(path);
  FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) throw Error(path + ": cannot open (" + std::strerror(errno) + ")");
  std::string s;
  char buf[1 << 16];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) s.append(buf, n);
  std::fclose(f);
  return s;
}

bool is_directory(const std::string& p) {
  struct stat st;
  return ::stat(p.c_str(), &st) == 0 && S_ISDIR(st.st_mode);
}

}  // namespace

std::string result_to_json_line(const EpisodeResult& r) {
  // Written field by field to keep StreamVLN's fields first (nlohmann's ordered_json needs
  // 3.9; JetPack 5 ships 3.7).
  std::string acts;
  for (int a : r.actions) acts += static_cast<char>('0' + a);  // one digit per action, VLN-CE codes
  std::string out = "{";
  const auto add = [&out](const char* key, const json& value) {
    if (out.size() > 1) out += ",";
    out += "\"";
    out += key;
    out += "\":";
    out += value.dump();
  };
  add("scene_id", r.scene_id);
  add("episode_id", r.episode_id);
  add("success", r.success ? 1.0 : 0.0);
  add("spl", r.spl);
  add("os", r.os ? 1.0 : 0.0);
  add("ne", finite_or(r.ne, -1.0));  // JSON has no infinity: -1 marks "unreachable"
  add("steps", r.steps);
  add("episode_instruction", r.episode_instruction);
  add("trajectory_id", r.trajectory_id);
  add("tl", r.tl);
  add("ndtw", r.ndtw);
  add("geodesic_distance", r.geodesic_distance);
  add("stop_called", r.stop_called);
  add("collisions", r.collisions);
  add("agent", r.agent);
  add("wall_s", r.wall_s);
  add("actions", acts);
  return out + "}";
}

EpisodeResult result_from_json(const std::string& line, const std::string& where) {
  json j;
  try {
    j = json::parse(line);
  } catch (const json::exception& e) {
    throw Error(where + ": not a JSON result line (" + e.what() + ")");
  }
  const auto need = [&](const char* k) -> const json& {
    if (!j.contains(k)) throw Error(where + ": missing field \"" + k + "\"");
    return j[k];
  };
  // get<int> converts a float beyond the type's range with undefined behaviour: an integer
  // field holds an integer in range (written as 12 or 12.0).
  const auto whole = [&](const json& v, const char* k, int64_t lo, int64_t hi) -> int64_t {
    if (v.is_number_unsigned()
            ? v.get<uint64_t>() <= static_cast<uint64_t>(hi)
            : v.is_number_integer() && v.get<int64_t>() >= lo && v.get<int64_t>() <= hi)
      return v.get<int64_t>();
    if (v.is_number_float()) {
      const double x = v.get<double>();
      if (x == std::floor(x) && x >= static_cast<double>(lo) && x < static_cast<double>(hi) + 1.0)
        return static_cast<int64_t>(x);
    }
    throw Error(where + ": field \"" + k + "\": found " + v.dump().substr(0, 40) +
                ", expected an integer in " + std::to_string(lo) + ".." + std::to_string(hi));
  };
  constexpr int64_t kIntMin = std::numeric_limits<int>::min();
  constexpr int64_t kIntMax = std::numeric_limits<int>::max();
  constexpr int64_t kInt64Min = std::numeric_limits<int64_t>::min();
  constexpr int64_t kInt64Max = std::numeric_limits<int64_t>::max();
  EpisodeResult r;
  try {
    r.scene_id = need("scene_id").get<std::string>();
    r.episode_id = whole(need("episode_id"), "episode_id", kInt64Min, kInt64Max);
    r.success = need("success").get<double>() > 0.5;
    r.spl = need("spl").get<double>();
    r.os = need("os").get<double>() > 0.5;
    r.ne = need("ne").get<double>();
    r.steps = static_cast<int>(whole(need("steps"), "steps", kIntMin, kIntMax));
    r.episode_instruction = j.value("episode_instruction", "");
    if (j.contains("trajectory_id"))
      r.trajectory_id = whole(j["trajectory_id"], "trajectory_id", kInt64Min, kInt64Max);
    r.tl = j.value("tl", 0.0);
    r.ndtw = j.value("ndtw", 0.0);
    r.geodesic_distance = j.value("geodesic_distance", 0.0);
    r.stop_called = j.value("stop_called", false);
    if (j.contains("collisions"))
      r.collisions = static_cast<int>(whole(j["collisions"], "collisions", kIntMin, kIntMax));
    r.agent = j.value("agent", "");
    r.wall_s = j.value("wall_s", 0.0);
    for (char c : j.value("actions", std::string())) r.actions.push_back(c - '0');
  } catch (const json::exception& e) {
    throw Error(where + ": a field has the wrong type (" + e.what() + ")");
  }
  return r;
}

std::vector<EpisodeResult> read_results_file(const std::string& path, bool repair) {
  std::vector<EpisodeResult> out;
  const auto lines = read_complete_lines(path, repair);
  for (size_t i = 0; i < lines.size(); ++i)
    if (!lines[i].empty())
      out.push_back(result_from_json(lines[i], path + ":" + std::to_string(i + 1)));
  return out;
}

void append_result_line(const std::string& path, const EpisodeResult& r) {
  const std::string line = result_to_json_line(r) + "\n";
  append_durably(path, line.data(), line.size());
}

EvalSummary summarize(const std::vector<EpisodeResult>& results, int expected) {
  EvalSummary s;
  s.episodes = static_cast<int>(results.size());
  s.expected = expected;
  s.complete = expected > 0 && s.episodes >= expected;
  if (!results.empty()) s.agent = results.front().agent;
  int ne_count = 0;
  for (const EpisodeResult& r : results) {
    s.success += r.success;
    s.oracle_success += r.os;
    s.spl += r.spl;
    if (r.ne >= 0) {
      s.ne += r.ne;
      ++ne_count;
    }
    s.tl += r.tl;
    s.ndtw += r.ndtw;
    s.steps += r.steps;
  }
  if (s.episodes > 0) {
    const double n = s.episodes;
    s.success /= n;
    s.oracle_success /= n;
    s.spl /= n;
    s.tl /= n;
    s.ndtw /= n;
    s.steps /= n;
  }
  if (ne_count > 0) s.ne /= ne_count;
  return s;
}

std::string summary_to_json(const EvalSummary& s) {
  json j = {{"agent", s.agent},
            {"episodes", s.episodes},
            {"expected", s.expected},
            {"complete", s.complete},
            {"success", s.success},
            {"spl", s.spl},
            {"os", s.oracle_success},
            {"ne", s.ne},
            {"tl", s.tl},
            {"ndtw", s.ndtw},
            {"steps", s.steps},
            {"ndtw_reference", s.ndtw_reference}};
  return j.dump(2);
}

void print_summary_table(std::FILE* out, const EvalSummary& s) {
  std::fprintf(out, "%-10s %8s %7s %7s %7s %7s %7s %7s %7s\n", "agent", "episodes", "SR", "OSR",
               "SPL", "NE", "TL", "nDTW", "steps");
  std::fprintf(out, "%-10s %8d %7.2f %7.2f %7.2f %7.2f %7.2f %7.2f %7.1f\n", s.agent.c_str(),
               s.episodes, 100 * s.success, 100 * s.oracle_success, 100 * s.spl, s.ne, s.tl,
               100 * s.ndtw, s.steps);
  if (s.expected > 0 && !s.complete)
    std::fprintf(out, "(incomplete: %d of %d episodes)\n", s.episodes, s.expected);
}

std::vector<std::string> result_files_in(const std::string& p) {
  if (!is_directory(p)) {
    if (!file_exists(p)) throw Error(p + ": no such results directory or file");
    return {p};
  }
  std::vector<std::string> files;
  DIR* d = ::opendir(p.c_str());
  if (!d) throw Error(p + ": cannot list directory");
  while (dirent* e = ::readdir(d)) {
    const std::string name = e->d_name;
    if (name.rfind("results", 0) == 0 && name.size() > 6 &&
        name.compare(name.size() - 6, 6, ".jsonl") == 0)
      files.push_back(p + "/" + name);
  }
  ::closedir(d);
  std::sort(files.begin(), files.end());
  if (files.empty()) throw Error(p + ": no results*.jsonl files in this directory");
  return files;
}

namespace {
// What the shards' run files record: each its expected count (the sum is the merged run's)
// and its shard "i/N". `readable` is false when a directory or run file could not be read.
struct RunFiles {
  int expected = 0;
  bool readable = true;
  std::map<std::string, std::string> shards;  // run file -> its "shard"
};

// run.json or run-shard-i-of-N.json (not a temporary file beside one).
bool is_run_file(const std::string& name) {
  return name == "run.json" || (starts_with(name, "run-shard-") && ends_with(name, ".json"));
}

RunFiles read_run_files(const std::vector<std::string>& dirs) {
  RunFiles out;
  for (const std::string& d : dirs) {
    DIR* dir = is_directory(d) ? ::opendir(d.c_str()) : nullptr;
    if (!dir) {
      out.readable = false;
      continue;
    }
    while (dirent* e = ::readdir(dir)) {
      const std::string name = e->d_name;
      if (!is_run_file(name)) continue;
      try {
        const json j = json::parse(read_plain(d + "/" + name));
        out.expected += j.value("expected", 0);
        out.shards[d + "/" + name] = j.value("shard", "0/1");
      } catch (const std::exception&) {
        out.readable = false;
      }
    }
    ::closedir(dir);
  }
  if (!out.readable) out.expected = 0;
  return out;
}

// Throws unless the run files name every shard of one split and the results hold all their
// episodes.
void require_complete(const std::vector<std::string>& dirs, const RunFiles& runs,
                      const EvalSummary& summary) {
  const std::string where = "merge " + dirs.front() + (dirs.size() > 1 ? " ..." : "");
  if (!runs.readable || runs.shards.empty())
    throw Error(where + ": --complete: no readable run file (run.json or run-shard-i-of-N.json)");
  int count = 0;
  std::set<int> indices;
  for (const auto& [file, shard] : runs.shards) {
    int i = 0, n = 0;
    try {
      parse_shard(shard, &i, &n);
    } catch (const Error&) {
      throw Error(file + ": shard \"" + shard + "\", expected i/N");
    }
    if (count != 0 && n != count)
      throw Error(where + ": --complete: the run files are shards of " + std::to_string(count) +
                  " and of " + std::to_string(n) + " (two different splits)");
    count = n;
    indices.insert(i);
  }
  for (int i = 0; i < count; ++i)
    if (!indices.count(i))
      throw Error(where + ": --complete: shard " + std::to_string(i) + "/" + std::to_string(count) +
                  " has no run file (never started?)");
  if (summary.episodes != summary.expected)
    throw Error(where + ": --complete: " + std::to_string(summary.episodes) + " of " +
                std::to_string(summary.expected) +
                " episodes have results; rerun the unfinished shards (they resume)");
}
}  // namespace

MergeReport merge_runs(const std::vector<std::string>& dirs, const std::string& out_dir,
                       bool complete) {
  if (dirs.empty()) throw Error("merge: expected at least one results directory");
  MergeReport rep;
  std::set<int64_t> seen;
  for (const std::string& d : dirs)
    for (const std::string& f : result_files_in(d))
      for (EpisodeResult& r : read_results_file(f, false)) {
        if (!seen.insert(r.episode_id).second) {
          ++rep.duplicates;
          continue;
        }
        rep.results.push_back(std::move(r));
      }
  std::sort(
      rep.results.begin(), rep.results.end(),
      [](const EpisodeResult& a, const EpisodeResult& b) { return a.episode_id < b.episode_id; });
  const RunFiles runs = read_run_files(dirs);
  rep.summary = summarize(rep.results, runs.expected);
  if (complete) require_complete(dirs, runs, rep.summary);
  if (!out_dir.empty()) {
    make_directories(out_dir);
    std::string all;
    for (const EpisodeResult& r : rep.results) all += result_to_json_line(r) + "\n";
    write_maybe_gzip(out_dir + "/results.jsonl", all);
    write_maybe_gzip(out_dir + "/summary.json", summary_to_json(rep.summary) + "\n");
  }
  return rep;
}

int run_merge_command(const std::vector<std::string>& dirs, const std::string& out_dir,
                      bool complete) {
  const MergeReport rep = merge_runs(dirs, out_dir, complete);
  if (rep.duplicates > 0)
    std::fprintf(stderr, "merge: %d duplicate episode(s) ignored (first directory wins)\n",
                 rep.duplicates);
  print_summary_table(stdout, rep.summary);
  return 0;
}

CompareReport compare_runs(const std::string& a, const std::string& b) {
  const auto load = [](const std::string& p) {
    std::vector<EpisodeResult> all;
    for (const std::string& f : result_files_in(p))
      for (EpisodeResult& r : read_results_file(f, false)) all.push_back(std::move(r));
    return all;
  };
  return compare_results(load(a), load(b));
}

CompareReport compare_results(const std::vector<EpisodeResult>& a,
                              const std::vector<EpisodeResult>& b) {
  const auto by_id = [](const std::vector<EpisodeResult>& results) {
    std::map<int64_t, const EpisodeResult*> m;
    for (const EpisodeResult& r : results) m.emplace(r.episode_id, &r);
    return m;
  };
  const auto ra = by_id(a), rb = by_id(b);
  CompareReport rep;
  std::vector<EpisodeResult> ca, cb;
  for (const auto& kv : ra) {
    const auto it = rb.find(kv.first);
    if (it == rb.end()) continue;
    ++rep.common;
    if (kv.second->actions == it->second->actions) ++rep.same_actions;
    ca.push_back(*kv.second);
    cb.push_back(*it->second);
    const bool sa = kv.second->success, sb = it->second->success;
    if (sa && sb)
      ++rep.both;
    else if (!sa && !sb)
      ++rep.neither;
    else if (sa)
      rep.only_a.push_back(kv.first);
    else
      rep.only_b.push_back(kv.first);
  }
  rep.summary_a = summarize(ca, 0);
  rep.summary_b = summarize(cb, 0);
  rep.mcnemar_p =
      exact_mcnemar_p(static_cast<int>(rep.only_a.size()), static_cast<int>(rep.only_b.size()));
  return rep;
}

double exact_mcnemar_p(int only_a, int only_b) {
  const int n = only_a + only_b, k = std::min(only_a, only_b);
  if (n == 0) return 1;
  // P(X <= k) for X ~ Binomial(n, 1/2), each term from lgamma so that n in the thousands
  // neither overflows nor underflows before the sum.
  double tail = 0;
  for (int i = 0; i <= k; ++i)
    tail += std::exp(std::lgamma(n + 1.0) - std::lgamma(i + 1.0) - std::lgamma(n - i + 1.0) -
                     n * std::log(2.0));
  return std::min(1.0, 2 * tail);
}

int run_compare_command(const std::string& a, const std::string& b) {
  const CompareReport r = compare_runs(a, b);
  std::printf("%d common episodes: both solved %d, neither %d, only A %zu, only B %zu\n", r.common,
              r.both, r.neither, r.only_a.size(), r.only_b.size());
  std::printf("same actions in %d of %d; exact McNemar test of the success difference: p = %.3g\n",
              r.same_actions, r.common, r.mcnemar_p);
  std::printf("A = %s\n", a.c_str());
  print_summary_table(stdout, r.summary_a);
  std::printf("B = %s\n", b.c_str());
  print_summary_table(stdout, r.summary_b);
  const auto list = [](const char* label, const std::vector<int64_t>& ids) {
    std::printf("%s:", label);
    for (int64_t id : ids) std::printf(" %lld", static_cast<long long>(id));
    std::printf("\n");
  };
  list("solved by A only", r.only_a);
  list("solved by B only", r.only_b);
  // A run with a stop head ("driver+<kind>") against the same backbone without one.
  const auto with_head = [](const std::string& agent) { return agent.rfind("driver+", 0) == 0; };
  const bool a_head = with_head(r.summary_a.agent), b_head = with_head(r.summary_b.agent);
  if (a_head != b_head)
    std::printf("stop head (%s): corrected %zu episodes, broke %zu (p = %.3g)\n",
                a_head ? "A" : "B", a_head ? r.only_a.size() : r.only_b.size(),
                a_head ? r.only_b.size() : r.only_a.size(), r.mcnemar_p);
  return 0;
}

}  // namespace edgevln::eval
