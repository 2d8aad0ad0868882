// What the fault tests share: the small inputs every command runs on, the check that every file
// a killed command left is whole, the comparisons with an uninterrupted run, the kill trials
// and a small tmpfs that fills up.
#pragma once

#include <gtest/gtest.h>
#include <sys/mount.h>
#include <sys/statvfs.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>
#include <random>
#include <set>
#include <string>
#include <tuple>
#include <vector>

#include "cli/cli-support.h"
#include "common/atomic-file.h"
#include "model/gguf-file.h"
#include "test-support.h"
#include "vision/image-io.h"

namespace edgevln::test::faults {

namespace fs = std::filesystem;
using nlohmann::json;

// Each binary's own scratch folder: ctest may run fault_tests and faults_heavy at once.
#ifdef EDGEVLN_FAULTS_HEAVY
constexpr const char* kScratch = "faults-heavy";
#else
constexpr const char* kScratch = "faults";
#endif

inline double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

inline std::string command_line(const std::vector<std::string>& words) {
  std::string line;
  for (const auto& w : words) line += w + " ";
  return line;
}

// The inputs, made once per test binary.
struct Inputs {
  std::string dir;
  std::string val;      // 8 val_unseen episodes (+ _gt): record, eval --agent driver,
                        // stop-head collect, full disk
  std::string val24;    // 24 val_unseen episodes: eval
  std::string micro;    // the micro pair (tied output, F32): stop-head collect, the trainers
  std::string train;    // 4 train episodes: train-backbone, train-vision
  std::string val_few;  // 4 val_unseen episodes: train-vision's held-out set
  std::string val_one;  // 1 val_unseen episode: train-backbone's held-out set
};

inline const Inputs& inputs() {
  static const Inputs in = [] {
    Inputs x;
    x.dir = scratch_dir(kScratch);
    x.val = x.dir + "/val_unseen.json.gz";
    x.train = x.dir + "/train.json.gz";
    x.val_few = x.dir + "/val_few.json.gz";
    x.val24 = x.dir + "/val24.json.gz";
    x.val_one = x.dir + "/val_one.json.gz";
    x.micro = x.dir + "/micro";
    for (const auto& [split, count, path] :
         {std::tuple{"val_unseen", 8, x.val}, std::tuple{"val_unseen", 24, x.val24},
          std::tuple{"train", 4, x.train}, std::tuple{"val_unseen", 4, x.val_few},
          std::tuple{"val_unseen", 1, x.val_one}}) {
      if (fs::exists(path)) continue;
      const CliRun r = run(std::string("episodes --split ") + split + " --count " +
                           std::to_string(count) + " --seed 1 --out " + path);
      EXPECT_EQ(r.status, 0) << r.output;
    }
    if (!fs::exists(x.micro + "/llm.gguf")) {
      const CliRun r =
          run("synth --preset micro --tied-output --weight-type f32 --ffn-type f32 "
              "--seed 5 --out " +
              x.micro);
      EXPECT_EQ(r.status, 0) << r.output;
    }
    return x;
  }();
  return in;
}

// A name a writer gives its file while it writes it (atomic replacement renames it into place).
inline bool is_temporary(const std::string& name) {
  return name.size() > 4 && (name.compare(name.size() - 4, 4, ".tmp") == 0 ||
                             name.find(".partial.") != std::string::npos);
}

// The files under `dir`, relative to it, temporaries included.
inline std::set<std::string> files_under(const std::string& dir) {
  std::set<std::string> files;
  if (!fs::exists(dir)) return files;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) files.insert(fs::relative(e.path(), dir).string());
  return files;
}

inline std::set<std::string> temporaries_under(const std::string& dir) {
  std::set<std::string> out;
  for (const auto& f : files_under(dir))
    if (is_temporary(fs::path(f).filename().string())) out.insert(f);
  return out;
}

// "" when every file under `dir` that a reader would open is whole: JSON parses, every line
// of a JSON-lines file parses, GGUF files hold all their tensors, PNGs decode. A last line
// without its newline is allowed only in the files `appended` names (the torn tail their
// readers cut off). Temporaries are not read: no reader opens them.
inline std::string whole_files_problem(const std::string& dir,
                                       const std::function<bool(const std::string&)>& appended) {
  for (const std::string& rel : files_under(dir)) {
    const std::string name = fs::path(rel).filename().string();
    const std::string path = dir + "/" + rel;
    if (is_temporary(name)) continue;
    const std::string ext = fs::path(name).extension().string();
    try {
      if (ext == ".json") {
        if (json::parse(read_file(path)).is_discarded()) return rel + ": not JSON";
      } else if (ext == ".jsonl") {
        const std::string text = read_file(path);
        const size_t complete = text.empty() ? 0 : text.rfind('\n') + 1;
        if (complete < text.size() && !appended(rel))
          return rel + ": ends in a line without its newline (a torn write)";
        size_t start = 0;
        while (start < complete) {
          const size_t end = text.find('\n', start);
          if (end > start && json::parse(text.substr(start, end - start)).is_discarded())
            return rel + ": a line that is not JSON";
          start = end + 1;
        }
      } else if (ext == ".gguf") {
        model::GgufFile file(path);
      } else if (ext == ".png") {
        if (rel.rfind("depth/", 0) == 0)
          (void)vision::decode_depth_png_mm(read_file(path), path);
        else
          (void)vision::load_image(path);
      } else if (ext != ".f32") {
        return rel + ": a file no reader expects";
      }
    } catch (const std::exception& e) {
      return rel + ": " + e.what();
    }
  }
  return "";
}

// `j` without the fields `drop` names ("a" or "a.b"): what differs between two runs of the same
// work (wall times).
inline json without(json j, const std::vector<std::string>& drop) {
  for (const std::string& key : drop) {
    const size_t dot = key.find('.');
    if (dot == std::string::npos)
      j.erase(key);
    else if (j.contains(key.substr(0, dot)))
      j[key.substr(0, dot)].erase(key.substr(dot + 1));
  }
  return j;
}

// The JSON lines of a file, each without the fields `drop` names.
inline std::vector<json> json_lines(const std::string& path, const std::vector<std::string>& drop) {
  std::vector<json> out;
  for (const std::string& line : lines_of(path))
    if (!line.empty()) out.push_back(without(json::parse(line), drop));
  return out;
}

inline void expect_same_bytes(const std::string& a, const std::string& b) {
  ASSERT_TRUE(fs::exists(a)) << a;
  ASSERT_TRUE(fs::exists(b)) << b;
  EXPECT_TRUE(read_file(a) == read_file(b)) << b << " differs from " << a;
}

// One command under kill -9.
struct FaultCommand {
  std::function<std::vector<std::string>(const std::string& out)> args;
  // "" when what a kill left in `out` is whole (whole_files_problem and the command's own).
  std::function<std::string(const std::string& out)> after_kill;
  // Expectations that `out`, killed and finished, holds the uninterrupted `reference`'s results.
  std::function<void(const std::string& reference, const std::string& out)> compare;
  // The units of work (episodes, frames, evaluations) whose results are in `out`: where the
  // kills landed.
  std::function<int(const std::string& out)> done;
};

struct FaultFigures {
  int trials = 0;
  int kills = 0;           // SIGKILLs that found the command running
  int ended_first = 0;     // runs that ended by themselves before their kill was due
  double run_s = 0;        // the run time the last delays were drawn within
  int temporaries = 0;     // writers' temporary files seen after kills
  int at_start = 0;        // kills that found no unit of work done
  int mid_run = 0;         // some done
  int at_end = 0;          // all done, the command not yet exited
  double reference_s = 0;  // the uninterrupted run
  double total_s = 0;      // the reference and all trials
};

// The reference run, then `trials` trials on fresh directories: each starts the command and
// kills it with SIGKILL after a delay drawn from `seed`'s generator, one to three times (the
// first delay within the run time, the later ones within half of it: a resumed run has less
// left to do), checking the files after each kill, then reruns it to the end and compares with
// the reference. The file listing must equal the reference's: no temporary left.
//
// The run time is the reference's until a first run ends before its kill: then the runs are
// faster than the reference was (it ran while other tests loaded the CPU, or before the page
// cache held the model), the run time becomes nine tenths of that run's, and the first kill is
// tried again at the same share of it on a fresh directory: kFirstKillTries tries in all.
inline FaultFigures kill_trials(const std::string& name, const FaultCommand& c, uint32_t seed,
                                int trials) {
  constexpr int kFirstKillTries = 3;
  FaultFigures f;
  const auto t0 = std::chrono::steady_clock::now();
  const std::string dir = scratch_dir(std::string(kScratch) + "/" + name);
  const std::string reference = dir + "/reference";
  fs::remove_all(reference);
  const CliRun r = run(command_line(c.args(reference)));
  f.reference_s = seconds_since(t0);
  EXPECT_EQ(r.status, 0) << r.output;
  if (r.status != 0) return f;
  const std::set<std::string> reference_files = files_under(reference);
  const int units = c.done(reference);
  double run_s = f.reference_s;
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> kills_in_trial(1, 3);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int trial = 0; trial < trials; ++trial) {
    const std::string out = dir + "/trial-" + std::to_string(trial);
    const std::string log = dir + "/trial-" + std::to_string(trial) + ".log";
    fs::remove_all(out);
    fs::remove(log);
    ++f.trials;
    const int planned = kills_in_trial(rng);
    std::string delays;
    for (int k = 0; k < planned; ++k) {
      const double share = unit(rng) * (k == 0 ? 1.0 : 0.5);
      KilledRun killed;
      double delay = 0;
      for (int attempt = 1;; ++attempt) {
        delay = share * run_s;
        delays += (delays.empty() ? "" : ", ") + std::to_string(delay);
        killed = kill_after(c.args(out), delay, log);
        if (killed.killed) break;
        ++f.ended_first;
        EXPECT_EQ(killed.status, 0)
            << name << " trial " << trial << " ended by itself, see " << log;
        if (k > 0 || attempt == kFirstKillTries || killed.status != 0) break;
        run_s = std::min(run_s, 0.9 * killed.ran_s);
        fs::remove_all(out);
      }
      if (!killed.killed) break;
      ++f.kills;
      f.temporaries += static_cast<int>(temporaries_under(out).size());
      const int done = c.done(out);
      (done == 0 ? f.at_start : done < units ? f.mid_run : f.at_end) += 1;
      const std::string problem = c.after_kill(out);
      EXPECT_EQ(problem, "") << name << " trial " << trial << ", kill " << k + 1 << " after "
                             << delay << " s";
    }
    const CliRun done = run(command_line(c.args(out)));
    EXPECT_EQ(done.status, 0) << name << " trial " << trial << " (kills at " << delays << " s):\n"
                              << done.output;
    if (done.status != 0) break;
    c.compare(reference, out);
    EXPECT_EQ(files_under(out), reference_files) << name << " trial " << trial;
    if (::testing::Test::HasFailure()) {
      ADD_FAILURE() << name << " trial " << trial << ": kills at " << delays << " s; left in "
                    << out << " and " << log;
      break;
    }
    fs::remove_all(out);
    fs::remove(log);
  }
  f.total_s = seconds_since(t0);
  f.run_s = run_s;
  std::printf(
      "faults %s: %d trials, %d kills (%d with none of the %d units of work done, %d "
      "mid-run, %d with all done), %d runs ended before their kill, %d temporaries seen "
      "after kills, reference run %.2f s, delays within %.2f s, all %.1f s\n",
      name.c_str(), f.trials, f.kills, f.at_start, units, f.mid_run, f.at_end, f.ended_first,
      f.temporaries, f.reference_s, f.run_s, f.total_s);
  std::fflush(stdout);
  return f;
}

// A tmpfs of `bytes` mounted on a fresh `dir` (as root, or as root of a user namespace the
// test re-ran itself in), unmounted when the guard goes.
class SmallDisk {
 public:
  SmallDisk(const std::string& dir, size_t bytes) : dir_(dir) {
    fs::remove_all(dir);
    fs::create_directories(dir);
    const std::string options = "size=" + std::to_string(bytes);
    if (::mount("tmpfs", dir.c_str(), "tmpfs", 0, options.c_str()) != 0)
      error_ = dir + ": mount -t tmpfs -o " + options + " failed (" + std::strerror(errno) + ")";
    else
      mounted_ = true;
  }
  ~SmallDisk() {
    if (mounted_ && ::umount2(dir_.c_str(), MNT_DETACH) != 0)
      std::fprintf(stderr, "%s: umount failed (%s)\n", dir_.c_str(), std::strerror(errno));
  }
  SmallDisk(const SmallDisk&) = delete;
  SmallDisk& operator=(const SmallDisk&) = delete;

  bool mounted() const { return mounted_; }
  const std::string& error() const { return error_; }
  uint64_t free_bytes() const {
    struct statvfs s;
    return ::statvfs(dir_.c_str(), &s) == 0 ? static_cast<uint64_t>(s.f_bavail) * s.f_frsize : 0;
  }
  // Fills the disk with `name` until at most `leave` bytes are free (tmpfs counts whole pages).
  void fill(const std::string& name, uint64_t leave) const {
    const std::string path = dir_ + "/" + name;
    FILE* f = std::fopen(path.c_str(), "ab");
    ASSERT_NE(f, nullptr) << path;
    std::setvbuf(f, nullptr, _IONBF, 0);
    static const char page[4096] = {};
    while (free_bytes() > leave) {
      const size_t n = std::min<uint64_t>(sizeof page, free_bytes() - leave);
      if (std::fwrite(page, 1, n, f) != n) break;
    }
    std::fclose(f);
  }

 private:
  std::string dir_;
  bool mounted_ = false;
  std::string error_;
};

}  // namespace edgevln::test::faults
