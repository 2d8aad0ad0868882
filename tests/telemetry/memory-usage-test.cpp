#include "telemetry/memory-usage.h"

#include "temp-tree.h"

#include <edgevln/edgevln.h>

#include "common/atomic-file.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <fcntl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cstring>

namespace edgevln::telemetry {
namespace {

using testing::TempTree;

const char* kStatus =
    "Name:\tedgevln\n"
    "VmPeak:\t  900000 kB\n"
    "VmHWM:\t  524288 kB\n"
    "VmRSS:\t  262144 kB\n"
    "Threads:\t4\n";

TEST(Memory, ParsesProcSelfStatus) {
  TempTree tree;
  tree.write("/proc/self/status", kStatus);
  ProcessMemory memory = read_process_memory(tree.root());
  EXPECT_EQ(memory.rss_bytes, 262144ull * 1024);
  EXPECT_EQ(memory.hwm_bytes, 524288ull * 1024);
  nlohmann::json j = memory;
  EXPECT_EQ(j["vm_hwm_bytes"], 524288ull * 1024);
}

TEST(Memory, MissingOrMalformedFieldNamesFileAndField) {
  TempTree tree;
  tree.write("/proc/self/status", "Name:\tx\nVmRSS:\t 10 kB\n");
  try {
    read_process_memory(tree.root());
    FAIL() << "expected edgevln::Error";
  } catch (const Error& error) {
    EXPECT_NE(std::string(error.what()).find("VmHWM"), std::string::npos) << error.what();
    EXPECT_NE(std::string(error.what()).find("/proc/self/status"), std::string::npos);
  }
  tree.write("/proc/self/status", "VmRSS:\t 10 MB\nVmHWM:\t 10 kB\n");
  EXPECT_THROW(read_process_memory(tree.root()), Error);
  tree.write("/proc/self/status", "VmRSS:\t ten kB\nVmHWM:\t 10 kB\n");
  EXPECT_THROW(read_process_memory(tree.root()), Error);
  TempTree empty;
  EXPECT_THROW(read_process_memory(empty.root()), Error);
}

TEST(Memory, ParsesMeminfo) {
  TempTree tree;
  tree.write("/proc/meminfo",
             "MemTotal:        7999964 kB\n"
             "MemFree:          200000 kB\n"
             "MemAvailable:    2999964 kB\n"
             "Buffers:           10000 kB\n");
  SystemMemory memory = read_system_memory(tree.root());
  EXPECT_EQ(memory.total_bytes, 7999964ull * 1024);
  EXPECT_EQ(memory.available_bytes, 2999964ull * 1024);
  EXPECT_EQ(memory.used_bytes, 5000000ull * 1024);
  tree.write("/proc/meminfo", "MemTotal: 100 kB\n");
  EXPECT_THROW(read_system_memory(tree.root()), Error);
  tree.write("/proc/meminfo", "MemTotal: 100 kB\nMemAvailable: 200 kB\n");
  EXPECT_THROW(read_system_memory(tree.root()), Error);
}

TEST(Memory, RealProcFilesParse) {
  ProcessMemory process = read_process_memory();
  EXPECT_GT(process.rss_bytes, 0u);
  EXPECT_GE(process.hwm_bytes, process.rss_bytes);
  SystemMemory system = read_system_memory();
  EXPECT_GT(system.total_bytes, 0u);
}

TEST(Memory, ResidencyOfAnonymousPages) {
  const std::size_t page = static_cast<std::size_t>(::sysconf(_SC_PAGESIZE));
  const std::size_t length = 8 * page;  // far below a huge page, so no THP surprises
  void* mapping =
      ::mmap(nullptr, length, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  ASSERT_NE(mapping, MAP_FAILED);
  auto* bytes = static_cast<unsigned char*>(mapping);
  EXPECT_EQ(resident_bytes(mapping, length), 0u);  // never touched
  bytes[0] = 1;
  bytes[3 * page] = 1;
  bytes[3 * page + 10] = 1;
  EXPECT_EQ(resident_bytes(mapping, length), 2 * page);
  // A region starting mid-page counts only its overlap.
  EXPECT_EQ(resident_bytes(bytes + page / 2, page), page / 2);
  EXPECT_EQ(resident_bytes(bytes + 3 * page + 100, 50), 50u);
  EXPECT_EQ(resident_bytes(mapping, 0), 0u);
  ::munmap(mapping, length);
  EXPECT_THROW(resident_bytes(mapping, length), Error);  // no longer mapped
}

TEST(Memory, ResidencyOfMappedFile) {
  TempTree tree;
  const std::size_t page = static_cast<std::size_t>(::sysconf(_SC_PAGESIZE));
  const std::string path = tree.write("/weights.bin", std::string(4 * page, 'w'));
  int fd = ::open(path.c_str(), O_RDONLY);
  ASSERT_GE(fd, 0);
  void* mapping = ::mmap(nullptr, 4 * page, PROT_READ, MAP_SHARED, fd, 0);
  ::close(fd);
  ASSERT_NE(mapping, MAP_FAILED);
  // Touch every page: afterwards the whole file is in the page cache.
  volatile unsigned sum = 0;
  for (std::size_t i = 0; i < 4 * page; i += page)
    sum += static_cast<const unsigned char*>(mapping)[i];
  (void)sum;
  EXPECT_EQ(resident_bytes(mapping, 4 * page), 4 * page);
  ::munmap(mapping, 4 * page);
}

TEST(Memory, FileResidencyMapsWithoutReading) {
  TempTree tree;
  const std::size_t page = static_cast<std::size_t>(::sysconf(_SC_PAGESIZE));
  const std::string content(4 * page + 100, 'w');
  const std::string path = tree.write("/weights.gguf", content);
  ASSERT_EQ(read_file(path), content);  // read through: now in the page cache
  const FileResidency residency = file_residency(path);
  EXPECT_EQ(residency.path, path);
  EXPECT_EQ(residency.bytes, content.size());
  EXPECT_EQ(residency.resident_bytes, content.size());
  nlohmann::json j = residency;
  EXPECT_EQ(j["bytes"], content.size());
  EXPECT_EQ(j["resident_bytes"], content.size());

  const FileResidency empty = file_residency(tree.write("/empty.gguf", ""));
  EXPECT_EQ(empty.bytes, 0u);
  EXPECT_EQ(empty.resident_bytes, 0u);
}

TEST(Memory, FileResidencyNamesTheBadFile) {
  TempTree tree;
  try {
    file_residency(tree.root() + "/absent.gguf");
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(tree.root() + "/absent.gguf: cannot open"),
              std::string::npos)
        << e.what();
  }
  try {
    file_residency(tree.root());
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("expected a regular file"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace edgevln::telemetry
