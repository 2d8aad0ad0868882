#include "telemetry/gpu-memory.h"

#include <ggml-backend.h>

#include <nlohmann/json.hpp>

namespace edgevln::telemetry {

namespace {

bool is_gpu(ggml_backend_dev_t device) {
  const auto type = ggml_backend_dev_type(device);
  return type == GGML_BACKEND_DEVICE_TYPE_GPU || type == GGML_BACKEND_DEVICE_TYPE_IGPU;
}

}  // namespace

std::vector<BackendDevice> backend_devices() {
  std::vector<BackendDevice> devices;
  for (size_t i = 0; i < ggml_backend_dev_count(); ++i) {
    ggml_backend_dev_t device = ggml_backend_dev_get(i);
    devices.push_back(
        {ggml_backend_dev_name(device), ggml_backend_dev_description(device), is_gpu(device)});
  }
  return devices;
}

std::vector<GpuMemory> read_gpu_memory() {
  std::vector<GpuMemory> memory;
  for (size_t i = 0; i < ggml_backend_dev_count(); ++i) {
    ggml_backend_dev_t device = ggml_backend_dev_get(i);
    if (!is_gpu(device)) continue;
    size_t free = 0, total = 0;
    ggml_backend_dev_memory(device, &free, &total);
    memory.push_back({ggml_backend_dev_name(device), total, free, total > free ? total - free : 0});
  }
  return memory;
}

void to_json(nlohmann::json& j, const BackendDevice& device) {
  j = nlohmann::json{
      {"name", device.name}, {"description", device.description}, {"gpu", device.gpu}};
}

void to_json(nlohmann::json& j, const GpuMemory& memory) {
  j = nlohmann::json{{"device", memory.device},
                     {"total_bytes", memory.total_bytes},
                     {"free_bytes", memory.free_bytes},
                     {"used_bytes", memory.used_bytes}};
}

}  // namespace edgevln::telemetry
