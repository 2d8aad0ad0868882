// Memory of the GPU backends this build of llama.cpp has (CUDA, Vulkan, Metal, ...), from
// ggml's device registry. A build without one has no GPU device, and GPU memory is then
// reported absent, never as 0.
#pragma once

#include <nlohmann/json_fwd.hpp>

#include <cstdint>
#include <string>
#include <vector>

namespace edgevln::telemetry {

struct BackendDevice {
  std::string name;         // ggml's device name: "CPU", "CUDA0", "Vulkan0", ...
  std::string description;  // e.g. the GPU's marketing name
  bool gpu = false;         // a discrete or integrated GPU (layers can be offloaded to it)
};

// Every device of the build, in ggml's registry order.
std::vector<BackendDevice> backend_devices();

struct GpuMemory {
  std::string device;
  std::uint64_t total_bytes = 0;
  std::uint64_t free_bytes = 0;
  std::uint64_t used_bytes = 0;  // total - free: device-wide, every process counts
};

// One entry per GPU device; empty without a GPU backend. On unified-memory boards (Jetson)
// the CUDA device reports the shared DRAM, so this is close to the system's used memory.
std::vector<GpuMemory> read_gpu_memory();

void to_json(nlohmann::json& j, const BackendDevice& device);
void to_json(nlohmann::json& j, const GpuMemory& memory);

}  // namespace edgevln::telemetry
