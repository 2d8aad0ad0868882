// Running the real `edgevln` executable from a test: its exit status and output.
#pragma once

#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <functional>
#include <string>
#include <thread>
#include <vector>

namespace edgevln::test {

struct CliRun {
  int status = -1;
  std::string output;  // stdout and stderr
};

inline CliRun run(const std::string& args) {
  CliRun result;
  const std::string command = std::string(EDGEVLN_CLI) + " " + args + " 2>&1";
  FILE* pipe = popen(command.c_str(), "r");
  std::array<char, 4096> buffer{};
  size_t n;
  while ((n = fread(buffer.data(), 1, buffer.size(), pipe)) > 0)
    result.output.append(buffer.data(), n);
  const int raw = pclose(pipe);
  result.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : 128 + WTERMSIG(raw);
  return result;
}

// Every line of a text file (none when it does not exist).
inline std::vector<std::string> lines_of(const std::string& path) {
  std::vector<std::string> lines;
  std::ifstream in(path);
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

// Starts the executable with `args` and kills it with SIGKILL, as a crash or a power cut would,
// once `ready` holds (polled every 2 ms) or after `seconds`.
inline void kill_when(std::vector<std::string> args, const std::function<bool()>& ready,
                      int seconds = 60) {
  args.insert(args.begin(), EDGEVLN_CLI);
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid = 0;
  ASSERT_EQ(posix_spawn(&pid, EDGEVLN_CLI, nullptr, nullptr, argv.data(), environ), 0);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(seconds);
  while (!ready() && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  kill(pid, SIGKILL);
  int status = 0;
  waitpid(pid, &status, 0);
}

// How a run that kill_after started ended.
struct KilledRun {
  bool killed = false;  // SIGKILL found it running
  int status = -1;      // its exit status when it ended by itself first
  double ran_s = 0;     // from its start until it ended or was killed
};

// Starts the executable with `args`, its stdout and stderr appended to `log`, and kills it with
// SIGKILL after `delay_s` seconds unless it has ended by then.
inline KilledRun kill_after(std::vector<std::string> args, double delay_s, const std::string& log) {
  KilledRun result;
  args.insert(args.begin(), EDGEVLN_CLI);
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t files;
  posix_spawn_file_actions_init(&files);
  posix_spawn_file_actions_addopen(&files, 1, log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
  posix_spawn_file_actions_adddup2(&files, 1, 2);
  pid_t pid = 0;
  const int spawned = posix_spawn(&pid, EDGEVLN_CLI, &files, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&files);
  EXPECT_EQ(spawned, 0) << EDGEVLN_CLI;
  if (spawned != 0) return result;
  const auto started = std::chrono::steady_clock::now();
  const auto deadline = started + std::chrono::microseconds(static_cast<int64_t>(delay_s * 1e6));
  const auto ran_s = [&] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  };
  int status = 0;
  while (std::chrono::steady_clock::now() < deadline) {
    if (waitpid(pid, &status, WNOHANG) == pid) {
      result.status = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
      result.ran_s = ran_s();
      return result;
    }
    std::this_thread::sleep_for(std::chrono::microseconds(500));
  }
  kill(pid, SIGKILL);
  waitpid(pid, &status, 0);
  result.ran_s = ran_s();
  result.killed = WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL;
  if (!result.killed)
    result.status = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  return result;
}

// Exit status 1 with one "error: " line holding `fragment`.
inline void expect_clean_failure(const CliRun& r, const std::string& fragment) {
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_NE(r.output.find("error: "), std::string::npos) << r.output;
  EXPECT_NE(r.output.find(fragment), std::string::npos) << r.output;
}

}  // namespace edgevln::test
