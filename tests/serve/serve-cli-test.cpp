// The real `edgevln serve` process: it refuses an unsafe bind, prints the port it picked,
// answers, and stops cleanly on SIGTERM and SIGINT.
#include <gtest/gtest.h>
#include <httplib.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <string>

#include "test-support.h"

namespace {

struct Child {
  pid_t pid = -1;
  FILE* out = nullptr;  // its stdout and stderr
};

Child start(const std::string& args) {
  int pipe_fds[2];
  EXPECT_EQ(pipe(pipe_fds), 0);
  Child child;
  child.pid = fork();
  if (child.pid == 0) {
    dup2(pipe_fds[1], 1);
    dup2(pipe_fds[1], 2);
    close(pipe_fds[0]);
    close(pipe_fds[1]);
    const std::string command = std::string("exec ") + EDGEVLN_CLI + " " + args;
    execl("/bin/sh", "sh", "-c", command.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  close(pipe_fds[1]);
  child.out = fdopen(pipe_fds[0], "r");
  return child;
}

std::string read_line(FILE* out) {
  char buffer[1024];
  return fgets(buffer, sizeof(buffer), out) ? buffer : "";
}

std::string read_rest(FILE* out) {
  std::string text, line;
  while (!(line = read_line(out)).empty()) text += line;
  return text;
}

int wait_exit(pid_t pid) {
  int status = 0;
  waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

std::string model_flags() {
  const auto files = edgevln::test::tiny_backbone();
  return "--model " + files.llm_path + " --vision " + files.vision_path;
}

}  // namespace

TEST(ServeCli, NonLoopbackWithoutTokenRefusesToStart) {
  Child child = start("serve " + model_flags() + " --host 0.0.0.0 --port 0");
  const std::string output = read_rest(child.out);
  fclose(child.out);
  EXPECT_EQ(wait_exit(child.pid), 1) << output;
  EXPECT_NE(output.find("error: serve: --host 0.0.0.0 is not a loopback address"),
            std::string::npos)
      << output;
  EXPECT_EQ(output.find("listening"), std::string::npos) << output;
}

TEST(ServeCli, ServesAndStopsCleanlyOnSignals) {
  for (int signal : {SIGTERM, SIGINT}) {
    Child child = start("serve " + model_flags() + " --port 0 --token t0k --instruction go");
    const std::string banner = read_line(child.out);
    const size_t colon = banner.rfind(':');
    ASSERT_NE(banner.find("listening on http://127.0.0.1:"), std::string::npos) << banner;
    const int port = std::stoi(banner.substr(colon + 1));
    httplib::Client client("127.0.0.1", port);
    EXPECT_EQ(client.Get("/health")->status, 200);
    EXPECT_EQ(client.Get("/metrics")->status, 401);
    kill(child.pid, signal);
    const std::string rest = read_rest(child.out);
    fclose(child.out);
    EXPECT_EQ(wait_exit(child.pid), 0) << "signal " << signal << ": " << rest;
    EXPECT_NE(rest.find("edgevln serve: stopped"), std::string::npos) << rest;
  }
}
