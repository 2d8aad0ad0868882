// The board's power mode and clocks at the time of a measurement. On a Jetson the nvpmodel
// mode and the CPU, GPU and memory (EMC) clocks change latency two- to three-fold, so every
// figure carries them; what cannot be read is reported as unknown, never guessed.
#pragma once

#include <nlohmann/json_fwd.hpp>

#include <cstdint>
#include <optional>
#include <string>

namespace edgevln::telemetry {

struct PowerModeOptions {
  std::string root = "/";  // sysfs root (tests: a constructed tree)
  // Asked (`PROGRAM -q`) only when nvpmodel's status file is absent; empty = never.
  std::string nvpmodel_program = "nvpmodel";
};

struct PowerMode {
  std::optional<int> mode_id;  // nvpmodel mode number
  std::string mode_name;       // e.g. "MAXN_SUPER", "15W"; empty when unknown
  std::string mode_source;     // the file or command the mode came from; empty when unknown
  std::optional<std::uint64_t> cpu_min_hz, cpu_max_hz;  // current clocks over online cores
  std::string cpu_governor;                             // cpu0's cpufreq governor
  std::optional<std::uint64_t> gpu_hz;                  // integrated GPU's devfreq clock
  std::string gpu_device;                               // its devfreq name
  std::optional<std::uint64_t> emc_hz;                  // memory controller clock
};

// Reads, in this order: the mode from <root>/var/lib/nvpmodel/status ("pmode:0002 ...") and
// its name from <root>/etc/nvpmodel.conf ("< POWER_MODEL ID=2 NAME=MAXN_SUPER >"), else from
// `nvpmodel -q` when the program runs; CPU clocks from cpufreq's scaling_cur_freq (kHz);
// the GPU from /sys/class/devfreq/<gpu>/cur_freq; EMC from the BPMP debugfs clock (root
// only), the older debugfs clock or Thor's bwmgr devfreq. Never throws for a missing or
// unreadable source: that field stays unknown.
PowerMode read_power_mode(const PowerModeOptions& options = {});

// `nvpmodel -q` prints "NV Power Mode: MAXN_SUPER" then the mode number on the next line.
// Returns false when the text holds no such pair.
bool parse_nvpmodel_query(const std::string& text, int* mode_id, std::string* mode_name);

// {"mode": "MAXN_SUPER" | "unknown", "mode_id": 2 | null, "mode_source": ...,
//  "cpu_min_mhz", "cpu_max_mhz", "cpu_governor", "gpu_mhz", "gpu_device", "emc_mhz"}
// with "unknown" for every string and null for every number that could not be read.
void to_json(nlohmann::json& j, const PowerMode& mode);
// The inverse of to_json; throws nlohmann::json::exception for a missing or mistyped field.
void from_json(const nlohmann::json& j, PowerMode& mode);

// One line for tables and logs, e.g. "MAXN_SUPER (mode 2); CPU 1728 MHz; GPU 1020 MHz;
// EMC 3199 MHz" or "power mode unknown; CPU 2450-3100 MHz; GPU unknown; EMC unknown".
std::string power_mode_summary(const PowerMode& mode);

}  // namespace edgevln::telemetry
