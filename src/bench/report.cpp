#include "bench/report.h"

#include <cstdio>
#include <sstream>

namespace edgevln::bench {

namespace {

constexpr const char* kAbsent = "absent";
constexpr const char* kUnknown = "unknown";  // a power mode or clock that could not be read

std::string fixed(double value, int decimals) {
  char text[64];
  std::snprintf(text, sizeof(text), "%.*f", decimals, value);
  return text;
}

std::string megabytes(std::uint64_t bytes) {
  return fixed(static_cast<double>(bytes) / 1e6, 1);
}

std::string or_absent(const std::optional<double>& value, int decimals) {
  return value ? fixed(*value, decimals) : kAbsent;
}

// A category's mean step time, or "-" when the episode had no step of that kind.
std::string category_ms(const ConfigSummary& s, Category c, int decimals) {
  const auto& m = s.latency[static_cast<size_t>(c)];
  return m.steps == 0 ? "-" : fixed(m.total_ms, decimals);
}

std::string csv_field(const std::string& text) {
  if (text.find_first_of(",\"\n") == std::string::npos) return text;
  std::string quoted = "\"";
  for (char c : text) quoted += c == '"' ? std::string("\"\"") : std::string(1, c);
  return quoted + "\"";
}

std::string pad(const std::string& text, size_t width, bool left) {
  if (text.size() >= width) return text;
  const std::string fill(width - text.size(), ' ');
  return left ? text + fill : fill + text;
}

// Columns padded to their widest cell; the first (and, with text_last, the last) column is
// left-aligned text, the others right-aligned numbers.
std::string render(const std::vector<std::vector<std::string>>& cells, bool text_last) {
  std::vector<size_t> widths;
  for (const auto& row : cells)
    for (size_t i = 0; i < row.size(); ++i) {
      if (widths.size() <= i) widths.push_back(0);
      widths[i] = std::max(widths[i], row[i].size());
    }
  std::string out;
  for (const auto& row : cells) {
    for (size_t i = 0; i < row.size(); ++i)
      out += (i ? "  " : "") + pad(row[i], widths[i], i == 0 || (text_last && i + 1 == row.size()));
    while (!out.empty() && out.back() == ' ') out.pop_back();
    out += "\n";
  }
  return out;
}

std::string actions_text(const ConfigSummary& s) {
  return s.actions_consistent ? "same" : "MISMATCH (" + s.action_mismatch + ")";
}

// The mode's name, or "unknown"; the clocks are in the CSV, the JSON and the line below.
std::string power_mode_cell(const telemetry::PowerMode& mode) {
  if (!mode.mode_id) return "unknown";
  return mode.mode_name.empty() ? "mode " + std::to_string(*mode.mode_id) : mode.mode_name;
}

std::string power_mode_csv(const telemetry::PowerMode& mode) {
  const auto mhz = [](const std::optional<std::uint64_t>& hz) {
    return hz ? fixed(static_cast<double>(*hz) / 1e6, 1) : std::string(kUnknown);
  };
  return csv_field(power_mode_cell(mode)) + ',' +
         (mode.mode_id ? std::to_string(*mode.mode_id) : std::string(kUnknown)) + ',' +
         mhz(mode.cpu_max_hz) + ',' + mhz(mode.gpu_hz) + ',' + mhz(mode.emc_hz);
}

}  // namespace

std::string format_table(const std::vector<ConfigSummary>& rows) {
  std::vector<std::vector<std::string>> cells = {
      {"configuration", "size MB", "peak RSS MB", "sys used MB", "power W", "idle W",
       "energy/step J", "step ms", "gen ms", "window ms", "buffered ms", "spread ms", "actions",
       "power mode"}};
  for (const auto& s : rows) {
    cells.push_back(
        {configuration_label(s.config), megabytes(s.size_bytes),
         megabytes(s.peak_rss_bytes) + (s.selected.matched_idle ? "" : "*"),
         megabytes(s.system_used_peak_bytes), or_absent(s.mean_watts, 2),
         or_absent(s.idle_watts, 2), or_absent(s.energy_per_step_joules, 3),
         category_ms(s, Category::kAll, 1), category_ms(s, Category::kGeneration, 1),
         category_ms(s, Category::kWindowBoundary, 1), category_ms(s, Category::kBuffered, 2),
         fixed(s.step_ms_max - s.step_ms_min, 1), actions_text(s), power_mode_cell(s.power_mode)});
  }
  return render(cells, true);
}

std::string format_phases(const std::vector<ConfigSummary>& rows) {
  std::vector<std::vector<std::string>> cells = {{"configuration (ms per step)"}};
  for (const auto p : telemetry::kAllPhases) cells[0].push_back(telemetry::phase_name(p));
  cells[0].push_back("untimed");
  cells[0].push_back("total");
  for (const auto& s : rows) {
    const auto& m = s.latency[static_cast<size_t>(Category::kAll)];
    std::vector<std::string> row = {configuration_label(s.config)};
    for (double ms : m.phase_ms) row.push_back(fixed(ms, 2));
    row.push_back(fixed(m.untimed_ms, 2));
    row.push_back(fixed(m.total_ms, 2));
    cells.push_back(row);
  }
  return render(cells, false);
}

std::string summary_csv(const std::vector<ConfigSummary>& rows) {
  std::ostringstream out;
  out << "config,backbone,llm,vision,strategy,gpu_layers,stop_head,repeats,steps,generations,"
         "window_boundaries,buffered_steps,size_bytes,peak_rss_bytes,peak_rss_repeat,"
         "start_matched_idle,idle_resident_fraction,system_used_peak_bytes,gpu_used_peak_bytes,"
         "power_sensor,mean_power_w,idle_power_w,energy_per_step_j,step_ms,generation_ms,"
         "window_boundary_ms,buffered_ms,step_ms_min,step_ms_max,actions_consistent,power_mode,"
         "power_mode_id,cpu_max_mhz,gpu_mhz,emc_mhz\n";
  for (const auto& s : rows) {
    const auto steps = [&s](Category c) { return s.latency[static_cast<size_t>(c)].steps; };
    const auto ms = [&s](Category c) {
      const auto& m = s.latency[static_cast<size_t>(c)];
      return m.steps == 0 ? std::string() : fixed(m.total_ms, 4);
    };
    out << csv_field(configuration_label(s.config)) << ',' << csv_field(s.config.backbone.label)
        << ',' << csv_field(s.config.backbone.llm) << ',' << csv_field(s.config.backbone.vision)
        << ',' << s.config.strategy << ',' << s.config.gpu_layers << ',' << s.config.stop_head
        << ',' << s.repeats.size() << ',' << s.steps << ',' << steps(Category::kGeneration) << ','
        << steps(Category::kWindowBoundary) << ',' << steps(Category::kBuffered) << ','
        << s.size_bytes << ',' << s.peak_rss_bytes << ',' << s.selected.index + 1 << ','
        << (s.selected.matched_idle ? "true" : "false") << ',' << fixed(s.idle_resident_fraction, 4)
        << ',' << s.system_used_peak_bytes << ','
        << (s.gpu_used_peak_bytes ? std::to_string(*s.gpu_used_peak_bytes) : kAbsent) << ','
        << (s.power_sensor ? csv_field(*s.power_sensor) : kAbsent) << ','
        << or_absent(s.mean_watts, 4) << ',' << or_absent(s.idle_watts, 4) << ','
        << or_absent(s.energy_per_step_joules, 6) << ',' << ms(Category::kAll) << ','
        << ms(Category::kGeneration) << ',' << ms(Category::kWindowBoundary) << ','
        << ms(Category::kBuffered) << ',' << fixed(s.step_ms_min, 4) << ','
        << fixed(s.step_ms_max, 4) << ',' << (s.actions_consistent ? "true" : "false") << ','
        << power_mode_csv(s.power_mode) << '\n';
  }
  return out.str();
}

std::string phases_csv(const std::vector<ConfigSummary>& rows) {
  std::ostringstream out;
  out << "config,category,steps,phase,mean_ms\n";
  for (const auto& s : rows) {
    const std::string config = csv_field(configuration_label(s.config));
    for (size_t c = 0; c < kCategoryCount; ++c) {
      const auto& m = s.latency[c];
      const std::string prefix = config + ',' + kCategoryNames[c] + ',' + std::to_string(m.steps);
      for (size_t p = 0; p < telemetry::kPhaseCount; ++p)
        out << prefix << ',' << telemetry::phase_name(telemetry::kAllPhases[p]) << ','
            << fixed(m.phase_ms[p], 4) << '\n';
      out << prefix << ",untimed," << fixed(m.untimed_ms, 4) << '\n';
      out << prefix << ",total," << fixed(m.total_ms, 4) << '\n';
    }
  }
  return out.str();
}

nlohmann::json bench_json(const BenchInfo& info, const std::vector<ConfigSummary>& rows) {
  const auto optional_number = [](const auto& value) {
    return value ? nlohmann::json(*value) : nlohmann::json(nullptr);
  };
  nlohmann::json configs = nlohmann::json::array();
  for (const auto& s : rows) {
    const nlohmann::json latency = latency_json(s.latency);
    configs.push_back(
        {{"config", configuration_label(s.config)},
         {"backbone", s.config.backbone.label},
         {"llm", s.config.backbone.llm},
         {"vision", s.config.backbone.vision},
         {"strategy", s.config.strategy},
         {"gpu_layers", s.config.gpu_layers},
         {"stop_head", s.config.stop_head},
         {"steps", s.steps},
         {"size_bytes", s.size_bytes},
         {"peak_rss_bytes", s.peak_rss_bytes},
         {"system_used_peak_bytes", s.system_used_peak_bytes},
         {"gpu_used_peak_bytes", optional_number(s.gpu_used_peak_bytes)},
         {"selection",
          {{"idle_resident_fraction", s.idle_resident_fraction},
           {"start_resident_fractions", s.start_resident_fractions},
           {"repeat", s.selected.index + 1},
           {"matched_idle", s.selected.matched_idle}}},
         {"power_sensor", optional_number(s.power_sensor)},
         {"mean_power_w", optional_number(s.mean_watts)},
         {"idle_power_w", optional_number(s.idle_watts)},
         {"idle_subtracted", false},
         {"energy_per_step_j", optional_number(s.energy_per_step_joules)},
         {"latency", latency},
         {"step_ms_min", s.step_ms_min},
         {"step_ms_max", s.step_ms_max},
         {"actions_consistent", s.actions_consistent},
         {"action_mismatch",
          s.actions_consistent ? nlohmann::json(nullptr) : nlohmann::json(s.action_mismatch)},
         {"power_mode", s.power_mode},
         {"repeats", s.repeats}});
  }
  return {{"format", "edgevln-bench-v1"},
          {"frames", info.frames},
          {"frame_count", info.frame_count},
          {"instruction", info.instruction},
          {"repeats", info.repeats},
          {"residency_tolerance", info.residency_tolerance},
          {"idle_seconds", info.idle_seconds},
          {"power_rate_hz", info.power_rate_hz},
          {"action_period_ms", info.action_period_ms},
          {"configs", configs}};
}

}  // namespace edgevln::bench
