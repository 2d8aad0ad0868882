#include "telemetry/power-mode.h"

#include <nlohmann/json.hpp>

#include <sys/stat.h>
#include <unistd.h>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <regex>
#include <sstream>

#include "telemetry/sysfs-file.h"

namespace edgevln::telemetry {
namespace {

std::optional<std::uint64_t> read_optional_unsigned(const std::string& path) {
  const auto text = try_read_text_file(path);
  if (!text) return std::nullopt;
  try {
    return parse_unsigned(path, trim(*text));
  } catch (const std::exception&) {
    return std::nullopt;
  }
}

// "pmode:0002 fmode:quiet" -> 2.
std::optional<int> status_mode(const std::string& text) {
  static const std::regex pattern(R"(pmode:\s*([0-9]+))");
  std::smatch match;
  if (!std::regex_search(text, match, pattern)) return std::nullopt;
  return std::stoi(match[1].str());
}

std::string conf_mode_name(const std::string& conf, int id) {
  static const std::regex pattern(R"(<\s*POWER_MODEL\s+ID=([0-9]+)\s+NAME=([^\s>]+)\s*>)");
  std::istringstream lines(conf);
  std::string line;
  while (std::getline(lines, line)) {
    const auto first = line.find_first_not_of(" \t");
    if (first == std::string::npos || line[first] == '#') continue;
    std::smatch match;
    if (std::regex_search(line, match, pattern) && std::stoi(match[1].str()) == id)
      return match[2].str();
  }
  return {};
}

// PROGRAM as given when it holds a slash, else its first executable match in PATH.
std::string find_program(const std::string& program) {
  if (program.find('/') != std::string::npos)
    return ::access(program.c_str(), X_OK) == 0 ? program : std::string();
  const char* path = std::getenv("PATH");
  std::istringstream dirs(path != nullptr ? path : "");
  std::string dir;
  while (std::getline(dirs, dir, ':')) {
    if (dir.empty()) continue;
    const std::string candidate = dir + "/" + program;
    struct stat info {};
    if (::stat(candidate.c_str(), &info) == 0 && S_ISREG(info.st_mode) &&
        ::access(candidate.c_str(), X_OK) == 0)
      return candidate;
  }
  return {};
}

std::string shell_quoted(const std::string& text) {
  std::string quoted = "'";
  for (char c : text) quoted += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return quoted + "'";
}

std::optional<std::string> run_for_output(const std::string& executable) {
  FILE* pipe = ::popen((shell_quoted(executable) + " -q 2>/dev/null").c_str(), "r");
  if (pipe == nullptr) return std::nullopt;
  std::string output;
  char buffer[512];
  while (output.size() < 64 * 1024) {
    const size_t n = std::fread(buffer, 1, sizeof buffer, pipe);
    if (n == 0) break;
    output.append(buffer, n);
  }
  if (::pclose(pipe) != 0) return std::nullopt;
  return output;
}

void read_cpu_clocks(const std::string& root, PowerMode& mode) {
  for (const auto& file :
       glob_paths(under_root(root, "/sys/devices/system/cpu/cpu[0-9]*/cpufreq/scaling_cur_freq"))) {
    const auto khz = read_optional_unsigned(file);
    if (!khz) continue;
    const std::uint64_t hz = *khz * 1000;
    mode.cpu_min_hz = std::min(mode.cpu_min_hz.value_or(hz), hz);
    mode.cpu_max_hz = std::max(mode.cpu_max_hz.value_or(hz), hz);
  }
  if (const auto governor = try_read_text_file(
          under_root(root, "/sys/devices/system/cpu/cpu0/cpufreq/scaling_governor")))
    mode.cpu_governor = trim(*governor);
}

// Integrated GPUs by devfreq name: Orin (ga10b), Xavier (gv11b), TX2 (gp10b), Nano (gpu).
void read_gpu_clock(const std::string& root, PowerMode& mode) {
  static const std::regex gpu_name(R"(^[0-9a-f]+\.(ga10b|gv11b|gp10b|gpu)$)");
  for (const auto& dir : glob_paths(under_root(root, "/sys/class/devfreq/*"))) {
    const std::string name = dir.substr(dir.find_last_of('/') + 1);
    if (!std::regex_match(name, gpu_name)) continue;
    if (const auto hz = read_optional_unsigned(dir + "/cur_freq")) {
      mode.gpu_hz = hz;
      mode.gpu_device = name;
      return;
    }
  }
}

void read_emc_clock(const std::string& root, PowerMode& mode) {
  for (const char* path :
       {"/sys/kernel/debug/bpmp/debug/clk/emc/rate", "/sys/kernel/debug/clk/emc/clk_rate",
        "/sys/class/devfreq/bwmgr/cur_freq"}) {
    if (const auto hz = read_optional_unsigned(under_root(root, path))) {
      mode.emc_hz = hz;
      return;
    }
  }
}

nlohmann::json mhz_or_null(const std::optional<std::uint64_t>& hz) {
  if (!hz) return nullptr;
  return static_cast<double>(*hz) / 1e6;
}

std::string known_or_unknown(const std::string& text) {
  return text.empty() ? "unknown" : text;
}

std::string whole_mhz(std::uint64_t hz) { return std::to_string((hz + 500000) / 1000000); }

std::string mhz_text(const std::optional<std::uint64_t>& hz) {
  return hz ? whole_mhz(*hz) + " MHz" : "unknown";
}

}  // namespace

bool parse_nvpmodel_query(const std::string& text, int* mode_id, std::string* mode_name) {
  static const std::regex pattern(R"(NV Power Mode:\s*(\S+)\s*\r?\n\s*([0-9]+))");
  std::smatch match;
  if (!std::regex_search(text, match, pattern)) return false;
  *mode_name = match[1].str();
  *mode_id = std::stoi(match[2].str());
  return true;
}

PowerMode read_power_mode(const PowerModeOptions& options) {
  PowerMode mode;
  const std::string status_path = under_root(options.root, "/var/lib/nvpmodel/status");
  if (const auto status = try_read_text_file(status_path)) {
    mode.mode_id = status_mode(*status);
    if (mode.mode_id) {
      mode.mode_source = "/var/lib/nvpmodel/status";
      if (const auto conf = try_read_text_file(under_root(options.root, "/etc/nvpmodel.conf")))
        mode.mode_name = conf_mode_name(*conf, *mode.mode_id);
    }
  }
  if (!mode.mode_id && !options.nvpmodel_program.empty()) {
    const std::string executable = find_program(options.nvpmodel_program);
    int id = 0;
    std::string name;
    if (!executable.empty())
      if (const auto output = run_for_output(executable);
          output && parse_nvpmodel_query(*output, &id, &name)) {
        mode.mode_id = id;
        mode.mode_name = name;
        mode.mode_source = options.nvpmodel_program + " -q";
      }
  }
  read_cpu_clocks(options.root, mode);
  read_gpu_clock(options.root, mode);
  read_emc_clock(options.root, mode);
  return mode;
}

void to_json(nlohmann::json& j, const PowerMode& mode) {
  j = {{"mode", mode.mode_id ? known_or_unknown(mode.mode_name) : std::string("unknown")},
       {"mode_id", mode.mode_id ? nlohmann::json(*mode.mode_id) : nlohmann::json(nullptr)},
       {"mode_source", known_or_unknown(mode.mode_source)},
       {"cpu_min_mhz", mhz_or_null(mode.cpu_min_hz)},
       {"cpu_max_mhz", mhz_or_null(mode.cpu_max_hz)},
       {"cpu_governor", known_or_unknown(mode.cpu_governor)},
       {"gpu_mhz", mhz_or_null(mode.gpu_hz)},
       {"gpu_device", known_or_unknown(mode.gpu_device)},
       {"emc_mhz", mhz_or_null(mode.emc_hz)}};
}

void from_json(const nlohmann::json& j, PowerMode& mode) {
  const auto text = [&j](const char* key) {
    const std::string value = j.at(key).get<std::string>();
    return value == "unknown" ? std::string() : value;
  };
  const auto hz = [&j](const char* key) -> std::optional<std::uint64_t> {
    if (j.at(key).is_null()) return std::nullopt;
    return static_cast<std::uint64_t>(std::llround(j.at(key).get<double>() * 1e6));
  };
  mode = PowerMode{};
  if (!j.at("mode_id").is_null()) {
    mode.mode_id = j.at("mode_id").get<int>();
    mode.mode_name = text("mode");
  }
  mode.mode_source = text("mode_source");
  mode.cpu_min_hz = hz("cpu_min_mhz");
  mode.cpu_max_hz = hz("cpu_max_mhz");
  mode.cpu_governor = text("cpu_governor");
  mode.gpu_hz = hz("gpu_mhz");
  mode.gpu_device = text("gpu_device");
  mode.emc_hz = hz("emc_mhz");
}

std::string power_mode_summary(const PowerMode& mode) {
  std::string text;
  if (mode.mode_id)
    text = known_or_unknown(mode.mode_name) + " (mode " + std::to_string(*mode.mode_id) + ")";
  else
    text = "power mode unknown";
  text += "; CPU ";
  if (mode.cpu_min_hz && *mode.cpu_min_hz != *mode.cpu_max_hz)
    text += whole_mhz(*mode.cpu_min_hz) + "-" + mhz_text(mode.cpu_max_hz);
  else
    text += mhz_text(mode.cpu_max_hz);
  return text + "; GPU " + mhz_text(mode.gpu_hz) + "; EMC " + mhz_text(mode.emc_hz);
}

}  // namespace edgevln::telemetry
