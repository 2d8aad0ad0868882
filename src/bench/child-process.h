// Running this executable again as a child: each bench configuration gets a fresh process,
// so its VmHWM (which never goes down) is its own peak and not the largest so far.
#pragma once

#include <string>
#include <vector>

namespace edgevln::bench {

// posix_spawn of /proc/self/exe with `args` (argv[1..]), stdin/stdout/stderr inherited;
// waits and returns the exit status, 128 + N when killed by signal N. Throws edgevln::Error
// when the process cannot be started.
int run_self(const std::vector<std::string>& args);

}  // namespace edgevln::bench
