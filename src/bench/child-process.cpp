#include "bench/child-process.h"

#include <edgevln/edgevln.h>
#include <spawn.h>
#include <sys/wait.h>

#include <cerrno>
#include <cstring>

extern char** environ;

namespace edgevln::bench {

int run_self(const std::vector<std::string>& args) {
  const char* self = "/proc/self/exe";
  std::vector<char*> argv;
  std::string name = self;
  argv.push_back(name.data());
  std::vector<std::string> copies = args;
  for (auto& a : copies) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid = 0;
  const int spawned = ::posix_spawn(&pid, self, nullptr, nullptr, argv.data(), environ);
  if (spawned != 0)
    throw Error(std::string("bench: cannot start ") + self + " (" + std::strerror(spawned) + ")");
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR)
      throw Error(std::string("bench: waitpid failed (") + std::strerror(errno) + ")");
  }
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

}  // namespace edgevln::bench
