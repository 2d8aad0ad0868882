// Running the real `edgevln` executable from a test: its exit status and output.
#pragma once

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <string>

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

// Exit status 1 with one "error: " line holding `fragment`.
inline void expect_clean_failure(const CliRun& r, const std::string& fragment) {
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_NE(r.output.find("error: "), std::string::npos) << r.output;
  EXPECT_NE(r.output.find(fragment), std::string::npos) << r.output;
}

}  // namespace edgevln::test
