#include "telemetry/gpu-memory.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>

namespace edgevln::telemetry {
namespace {

// ggml's real registry: every build has the CPU device; GPU memory is reported for exactly
// the GPU devices, so a CPU-only build reports none (absent, not zero).
TEST(GpuMemory, OneEntryPerGpuDevice) {
  const auto devices = backend_devices();
  ASSERT_FALSE(devices.empty());
  EXPECT_TRUE(std::any_of(devices.begin(), devices.end(),
                          [](const BackendDevice& d) { return d.name == "CPU" && !d.gpu; }));
  const auto gpus = static_cast<std::size_t>(
      std::count_if(devices.begin(), devices.end(), [](const BackendDevice& d) { return d.gpu; }));
  const auto memory = read_gpu_memory();
  EXPECT_EQ(memory.size(), gpus);
  for (const auto& m : memory) {
    EXPECT_GT(m.total_bytes, 0u) << m.device;
    EXPECT_LE(m.free_bytes, m.total_bytes) << m.device;
    EXPECT_EQ(m.used_bytes, m.total_bytes - m.free_bytes) << m.device;
    nlohmann::json j = m;
    EXPECT_EQ(j["used_bytes"], m.used_bytes);
  }
  nlohmann::json j = devices.front();
  EXPECT_TRUE(j.contains("description"));
}

}  // namespace
}  // namespace edgevln::telemetry
