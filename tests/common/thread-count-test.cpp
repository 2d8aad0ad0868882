// --threads: 0 is every CPU the process may run on, and the range is ggml's.
#include <gtest/gtest.h>
#include <sched.h>

#include <string>
#include <thread>

#include "common/thread-count.h"
#include "edgevln/edgevln.h"
#include "test-support.h"

namespace edgevln {
namespace {

TEST(ThreadCount, ZeroIsEveryUsableCpuAndTheRangeIsGgmls) {
  cpu_set_t all;
  CPU_ZERO(&all);
  ASSERT_EQ(sched_getaffinity(0, sizeof all, &all), 0);
  EXPECT_EQ(resolve_thread_count(0), CPU_COUNT(&all));
  // On a thread narrowed to one CPU (as taskset -c or Slurm's binding narrow a process), 0 is 1.
  int narrowed = -1;
  std::thread([&] {
    cpu_set_t one;
    CPU_ZERO(&one);
    for (int cpu = 0; cpu < CPU_SETSIZE; ++cpu)
      if (CPU_ISSET(cpu, &all)) {
        CPU_SET(cpu, &one);
        break;
      }
    if (sched_setaffinity(0, sizeof one, &one) == 0) narrowed = resolve_thread_count(0);
  }).join();
  EXPECT_EQ(narrowed, 1);
  EXPECT_EQ(resolve_thread_count(3), 3);
  EXPECT_EQ(resolve_thread_count(kMaxThreads), kMaxThreads);
  EXPECT_EQ(test::error_of([] { resolve_thread_count(kMaxThreads + 1); }),
            "--threads: found 513, expected 0 (every CPU this process may use) to 512");
  EXPECT_NE(test::error_of([] { resolve_thread_count(-4); }).find("found -4"), std::string::npos);
}

}  // namespace
}  // namespace edgevln
