#include "telemetry/memory-usage.h"

#include "telemetry/sysfs-file.h"

#include <edgevln/edgevln.h>

#include <nlohmann/json.hpp>

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <optional>
#include <sstream>
#include <vector>

namespace edgevln::telemetry {

namespace {

// Finds "<field>:   <n> kB" in a /proc key-value file and returns bytes; nullopt when the
// field is absent, Error when present but malformed.
std::optional<std::uint64_t> kilobyte_field(const std::string& path, const std::string& text,
                                            const std::string& field) {
  std::istringstream lines(text);
  const std::string key = field + ":";
  for (std::string line; std::getline(lines, line);) {
    if (line.compare(0, key.size(), key) != 0) continue;
    std::istringstream value(line.substr(key.size()));
    std::string number;
    std::string unit;
    std::string extra;
    value >> number >> unit;
    if (number.empty() || unit != "kB" || (value >> extra)) {
      throw Error(path + ": field " + field + ": expected '<n> kB', found '" +
                  trim(line.substr(key.size())) + "'");
    }
    return parse_unsigned(path + ": field " + field, number) * 1024u;
  }
  return std::nullopt;
}

std::uint64_t required_field(const std::string& path, const std::string& text,
                             const std::string& field) {
  auto value = kilobyte_field(path, text, field);
  if (!value) throw Error(path + ": expected a " + field + " line, found none");
  return *value;
}

}  // namespace

ProcessMemory read_process_memory(const std::string& root) {
  const std::string path = under_root(root, "/proc/self/status");
  const std::string text = read_text_file(path);
  ProcessMemory memory;
  memory.rss_bytes = required_field(path, text, "VmRSS");
  memory.hwm_bytes = required_field(path, text, "VmHWM");
  return memory;
}

SystemMemory read_system_memory(const std::string& root) {
  const std::string path = under_root(root, "/proc/meminfo");
  const std::string text = read_text_file(path);
  SystemMemory memory;
  memory.total_bytes = required_field(path, text, "MemTotal");
  memory.available_bytes = required_field(path, text, "MemAvailable");
  if (memory.available_bytes > memory.total_bytes) {
    throw Error(path + ": expected MemAvailable <= MemTotal, found " +
                std::to_string(memory.available_bytes) + " > " +
                std::to_string(memory.total_bytes) + " bytes");
  }
  memory.used_bytes = memory.total_bytes - memory.available_bytes;
  return memory;
}

std::size_t resident_bytes(const void* address, std::size_t length) {
  if (length == 0) return 0;
  const long page_size_raw = ::sysconf(_SC_PAGESIZE);
  const auto page = static_cast<std::uintptr_t>(page_size_raw > 0 ? page_size_raw : 4096);
  const auto begin = reinterpret_cast<std::uintptr_t>(address);
  const std::uintptr_t end = begin + length;
  const std::uintptr_t first_page = begin & ~(page - 1);  // mincore needs page alignment
  const std::size_t pages = (end - first_page + page - 1) / page;
  std::vector<unsigned char> resident(pages);
  if (::mincore(reinterpret_cast<void*>(first_page), end - first_page, resident.data()) != 0) {
    throw Error(std::string("resident_bytes: mincore failed (") + std::strerror(errno) +
                "); expected a mapped region");
  }
  std::size_t bytes = 0;
  for (std::size_t i = 0; i < pages; ++i) {
    if ((resident[i] & 1u) == 0) continue;
    const std::uintptr_t page_begin = first_page + i * page;
    const std::uintptr_t lo = std::max(page_begin, begin);
    const std::uintptr_t hi = std::min(page_begin + page, end);
    bytes += hi - lo;
  }
  return bytes;
}

FileResidency file_residency(const std::string& path) {
  FileResidency residency;
  residency.path = path;
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw Error(path + ": cannot open (" + std::strerror(errno) + ")");
  struct stat info {};
  if (::fstat(fd, &info) != 0 || !S_ISREG(info.st_mode)) {
    ::close(fd);
    throw Error(path + ": expected a regular file");
  }
  residency.bytes = static_cast<std::uint64_t>(info.st_size);
  if (residency.bytes == 0) {
    ::close(fd);
    return residency;
  }
  void* mapping = ::mmap(nullptr, residency.bytes, PROT_READ, MAP_SHARED, fd, 0);
  const int map_errno = errno;
  ::close(fd);
  if (mapping == MAP_FAILED) throw Error(path + ": cannot map (" + std::strerror(map_errno) + ")");
  try {
    residency.resident_bytes = resident_bytes(mapping, residency.bytes);
  } catch (...) {
    ::munmap(mapping, residency.bytes);
    throw;
  }
  ::munmap(mapping, residency.bytes);
  return residency;
}

void to_json(nlohmann::json& j, const ProcessMemory& memory) {
  j = nlohmann::json{{"vm_rss_bytes", memory.rss_bytes}, {"vm_hwm_bytes", memory.hwm_bytes}};
}

void to_json(nlohmann::json& j, const SystemMemory& memory) {
  j = nlohmann::json{{"mem_total_bytes", memory.total_bytes},
                     {"mem_available_bytes", memory.available_bytes},
                     {"used_bytes", memory.used_bytes}};
}

void to_json(nlohmann::json& j, const FileResidency& residency) {
  j = nlohmann::json{{"path", residency.path},
                     {"bytes", residency.bytes},
                     {"resident_bytes", residency.resident_bytes}};
}

}  // namespace edgevln::telemetry
