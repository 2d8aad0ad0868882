// Resident memory: the process (VmRSS/VmHWM), the system (MemTotal - MemAvailable, which
// matters on unified-memory boards where the GPU's allocations live in the same DRAM), and
// the page residency of mmap'd weights.
#pragma once

#include <nlohmann/json_fwd.hpp>

#include <cstddef>
#include <cstdint>
#include <string>

namespace edgevln::telemetry {

struct ProcessMemory {
  std::uint64_t rss_bytes = 0;  // VmRSS: resident now
  std::uint64_t hwm_bytes = 0;  // VmHWM: peak resident ("high water mark")
};

struct SystemMemory {
  std::uint64_t total_bytes = 0;      // MemTotal
  std::uint64_t available_bytes = 0;  // MemAvailable
  std::uint64_t used_bytes = 0;       // MemTotal - MemAvailable
};

// Reads <root>/proc/self/status. Throws edgevln::Error naming the file and field when
// VmRSS or VmHWM is missing or not "<n> kB".
ProcessMemory read_process_memory(const std::string& root = "/");

// Reads <root>/proc/meminfo. Throws when MemTotal or MemAvailable is missing/malformed.
SystemMemory read_system_memory(const std::string& root = "/");

// Bytes of [address, address + length) whose pages are resident, via mincore(2). The
// region must lie inside one mapping (e.g. an mmap'd GGUF); partial first/last pages count
// only their overlap. Throws edgevln::Error when mincore fails (e.g. unmapped memory).
std::size_t resident_bytes(const void* address, std::size_t length);

// How much of a file is in the page cache: the file is mapped read-only (nothing is read or
// faulted in), mincore(2) asks which pages are resident, and it is unmapped again. For a
// weight file that a model has mmap'd, this is also the residency of the model's mapping.
struct FileResidency {
  std::string path;
  std::uint64_t bytes = 0;           // file size
  std::uint64_t resident_bytes = 0;  // of those, in the page cache now
};
// Throws edgevln::Error naming the file when it cannot be opened or mapped.
FileResidency file_residency(const std::string& path);

void to_json(nlohmann::json& j, const ProcessMemory& memory);
void to_json(nlohmann::json& j, const SystemMemory& memory);
void to_json(nlohmann::json& j, const FileResidency& residency);

}  // namespace edgevln::telemetry
