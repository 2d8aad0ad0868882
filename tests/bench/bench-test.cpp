// The bench's parts on constructed data: sweep expansion and validation, the repeat
// selection rule, folding repeats, step records, the result JSON and the CSV/table output.
#include <gtest/gtest.h>

#include <filesystem>
#include <sstream>

#include "bench/measurement.h"
#include "bench/replay.h"
#include "bench/report.h"
#include "bench/summary.h"
#include "bench/sweep.h"
#include "common/atomic-file.h"
#include "telemetry/gpu-memory.h"
#include "test-support.h"

namespace edgevln::bench {
namespace {

using test::error_of;

// Two real (empty) weight files per backbone folder.
Backbone make_backbone(const std::string& folder) {
  const std::string dir = test::scratch_dir("bench/" + folder);
  write_file_atomic(dir + "/llm.gguf", "llm");
  write_file_atomic(dir + "/vision.gguf", "vision");
  return {"", dir + "/llm.gguf", dir + "/vision.gguf"};
}

TEST(Sweep, ExpandsEveryCombinationBackbonesOutermost) {
  SweepAxes axes;
  axes.backbones = {make_backbone("f16"), make_backbone("q8_0")};
  axes.strategies = {"fast", "faithful"};
  const auto configs = expand_sweep(axes);
  ASSERT_EQ(configs.size(), 4u);
  EXPECT_EQ(configuration_label(configs[0]), "f16 fast gpu0 stop-off");
  EXPECT_EQ(configuration_label(configs[1]), "f16 faithful gpu0 stop-off");
  EXPECT_EQ(configuration_label(configs[3]), "q8_0 faithful gpu0 stop-off");
}

TEST(Sweep, RejectsBadAxesByName) {
  SweepAxes axes;
  axes.backbones = {make_backbone("f16")};
  auto bad = axes;
  bad.stop_heads = {"off", "on"};
  EXPECT_NE(error_of([&] {
              expand_sweep(bad);
            }).find("--stop-head: 'on' is neither off, a kind (mlp-vision"),
            std::string::npos);
  bad.stop_heads = {"off", "latte", "latte"};
  EXPECT_NE(error_of([&] { expand_sweep(bad); }).find("--stop-head: latte given twice"),
            std::string::npos);
  auto heads = axes;
  heads.stop_heads = {"off", "latte", "mlp-film"};
  EXPECT_EQ(expand_sweep(heads).size(), 3u);
  EXPECT_EQ(configuration_label(expand_sweep(heads)[1]), "f16 fast gpu0 stop-latte");
  bad = axes;
  bad.strategies = {"slow"};
  EXPECT_NE(
      error_of([&] { expand_sweep(bad); }).find("expected faithful, fast or pipelined, got 'slow'"),
      std::string::npos);
  bad = axes;
  bad.gpu_layers = {0, 8};
  EXPECT_NE(error_of([&] { expand_sweep(bad); }).find("--gpu-layers 8: this build has no GPU"),
            std::string::npos);
  bad.gpu_available = true;
  EXPECT_EQ(expand_sweep(bad).size(), 2u);
  bad.gpu_layers = {-1};
  EXPECT_NE(error_of([&] { expand_sweep(bad); }).find("expected >= 0"), std::string::npos);
  bad = axes;
  bad.strategies = {"fast", "fast"};
  EXPECT_NE(error_of([&] { expand_sweep(bad); }).find("--strategy: fast given twice"),
            std::string::npos);
  bad = axes;
  bad.backbones[0].vision += ".missing";
  EXPECT_NE(error_of([&] {
              expand_sweep(bad);
            }).find("vision GGUF '" + bad.backbones[0].vision + "': no such file"),
            std::string::npos);
  EXPECT_NE(error_of([] { expand_sweep({}); }).find("no backbone"), std::string::npos);
}

TEST(Sweep, PairsModelsWithVisionFilesAndReadsListFiles) {
  const auto shared = pair_backbones({"a/llm.gguf", "b/llm.gguf"}, {"v.gguf"});
  ASSERT_EQ(shared.size(), 2u);
  EXPECT_EQ(shared[1].vision, "v.gguf");
  EXPECT_NE(error_of([] {
              pair_backbones({"a", "b", "c"}, {"x", "y"});
            }).find("expected one file for all 3 --model files or one per --model, got 2"),
            std::string::npos);

  const std::string dir = test::scratch_dir("bench/list");
  write_file_atomic(dir + "/list.txt",
                    "# precisions\n\nf16/llm.gguf f16/vision.gguf\n/abs/llm.gguf v.gguf Q8\n");
  const auto listed = read_backbone_list(dir + "/list.txt");
  ASSERT_EQ(listed.size(), 2u);
  EXPECT_EQ(listed[0].llm, dir + "/f16/llm.gguf");
  EXPECT_EQ(listed[1].llm, "/abs/llm.gguf");
  EXPECT_EQ(listed[1].vision, dir + "/v.gguf");
  EXPECT_EQ(listed[1].label, "Q8");
  write_file_atomic(dir + "/bad.txt", "only-one-file.gguf\n");
  EXPECT_NE(error_of([&] {
              read_backbone_list(dir + "/bad.txt");
            }).find(dir + "/bad.txt:1: expected 'LLM.gguf VISION.gguf [LABEL]'"),
            std::string::npos);

  // Same folder name twice: the labels fall back to the LLM paths.
  SweepAxes axes;
  const auto one = make_backbone("x/tiny"), two = make_backbone("y/tiny");
  axes.backbones = {one, two};
  const auto configs = expand_sweep(axes);
  EXPECT_EQ(configs[0].backbone.label, one.llm);
  EXPECT_EQ(configs[1].backbone.label, two.llm);
}

TEST(Selection, FirstRepeatMatchingIdleElseClosest) {
  // Cold weights at idle: the first repeat starts cold, the next ones warm.
  auto s = select_repeat(0.0, {0.0, 1.0, 1.0}, 0.01);
  EXPECT_EQ(s.index, 0u);
  EXPECT_TRUE(s.matched_idle);
  // Warm at idle (files just written): the first within tolerance.
  s = select_repeat(1.0, {0.5, 0.995, 1.0}, 0.01);
  EXPECT_EQ(s.index, 1u);
  EXPECT_TRUE(s.matched_idle);
  // None within tolerance: the closest, earliest on a tie.
  s = select_repeat(0.0, {0.5, 0.3, 0.3}, 0.01);
  EXPECT_EQ(s.index, 1u);
  EXPECT_FALSE(s.matched_idle);
  EXPECT_THROW(select_repeat(0.0, {}, 0.01), Error);
}

TEST(StepRecord, KindsAndPhasesFromTheDriversTimings) {
  StepResult buffered;
  buffered.step = 3;
  buffered.timings.prune_ms = 0.5;
  buffered.timings.total_ms = 2.0;
  auto r = step_record(buffered);
  EXPECT_EQ(r.kind, telemetry::StepKind::kBuffered);
  EXPECT_EQ(r.step, 3u);
  EXPECT_DOUBLE_EQ(r.phase(telemetry::Phase::kBuffered), 1.5e-3);
  EXPECT_DOUBLE_EQ(r.phase(telemetry::Phase::kPrune), 0.5e-3);
  EXPECT_DOUBLE_EQ(r.untimed_seconds(), 0);

  StepResult call;
  call.generated = call.window_start = true;
  call.timings = {10, 20, 30, 1, 0.5, 2, 72};  // vision prefill decode prune tap stop_head total
  r = step_record(call);
  EXPECT_EQ(r.kind, telemetry::StepKind::kWindowBoundary);
  EXPECT_DOUBLE_EQ(r.phase(telemetry::Phase::kVision), 10e-3);
  EXPECT_DOUBLE_EQ(r.phase(telemetry::Phase::kPrefill), 20e-3);
  EXPECT_DOUBLE_EQ(r.phase(telemetry::Phase::kDecode), 30e-3);
  EXPECT_DOUBLE_EQ(r.phase(telemetry::Phase::kBuffered), 0);
  EXPECT_DOUBLE_EQ(r.phase(telemetry::Phase::kStopHead), 2e-3);
  EXPECT_NEAR(r.untimed_seconds(), 9e-3, 1e-12);
  call.window_start = false;
  EXPECT_EQ(step_record(call).kind, telemetry::StepKind::kGeneration);
}

RepeatMeasurement repeat(double step_ms, std::vector<int> actions, double start_fraction) {
  RepeatMeasurement m;
  m.steps = actions.size();
  m.actions = std::move(actions);
  const auto resident = static_cast<std::uint64_t>(start_fraction * 1000);
  m.weights_before = {{"llm.gguf", 1000, resident}};
  m.weights_after = {{"llm.gguf", 1000, 1000}};
  m.latency[0].steps = m.steps;
  m.latency[0].total_ms = step_ms;
  m.latency[0].phase_ms[0] = step_ms / 2;
  m.vm_hwm_bytes = static_cast<std::uint64_t>(step_ms * 1e6);
  m.system_used_peak_bytes = 5;
  return m;
}

TEST(Summary, MeansOverRepeatsPeakFromTheSelectedOne) {
  Configuration config;
  config.backbone.label = "tiny";
  std::vector<RepeatMeasurement> repeats = {repeat(10, {1, 2, 3}, 1.0), repeat(20, {1, 2, 3}, 0.0)};
  repeats[0].power = PowerMeasurement{"ina3221", "VDD_IN", 10, 3, 0.3, 200, 5};
  repeats[1].power = PowerMeasurement{"ina3221", "VDD_IN", 20, 6, 0.3, 200, 7};
  const auto s = summarize(config, 0.0, repeats, 0.01);
  EXPECT_EQ(s.size_bytes, 1000u);
  EXPECT_EQ(s.selected.index, 1u);  // the one that started cold, as at idle
  EXPECT_EQ(s.peak_rss_bytes, 20'000'000u);
  EXPECT_DOUBLE_EQ(s.latency[0].total_ms, 15);
  EXPECT_DOUBLE_EQ(s.latency[0].phase_ms[0], 7.5);
  EXPECT_DOUBLE_EQ(s.step_ms_min, 10);
  EXPECT_DOUBLE_EQ(s.step_ms_max, 20);
  EXPECT_DOUBLE_EQ(*s.mean_watts, 15);
  EXPECT_DOUBLE_EQ(*s.energy_per_step_joules, 1.5);  // (3/3 + 6/3) / 2
  EXPECT_DOUBLE_EQ(*s.idle_watts, 6);
  EXPECT_EQ(*s.power_sensor, "ina3221:VDD_IN");
  EXPECT_TRUE(s.actions_consistent);

  repeats[1].power.reset();  // one repeat without a reading: the columns are absent
  repeats[1].actions[2] = 0;
  const auto t = summarize(config, 0.0, repeats, 0.01);
  EXPECT_FALSE(t.mean_watts);
  EXPECT_FALSE(t.energy_per_step_joules);
  EXPECT_FALSE(t.actions_consistent);
  EXPECT_EQ(t.action_mismatch, "repeat 2 step 2: STOP vs RIGHT in repeat 1");

  repeats[1] = repeat(20, {1, 2}, 0.0);
  EXPECT_NE(error_of([&] {
              summarize(config, 0.0, repeats, 0.01);
            }).find("expected every repeat to replay 3 steps, one replayed 2"),
            std::string::npos);
}

TEST(Measurement, JsonRoundTripAndFieldErrors) {
  auto m = repeat(12.5, {1, 1, 2}, 0.25);
  m.power = PowerMeasurement{"rapl", "total", 30, 9, 0.3, 150, std::nullopt};
  m.gpu_used_peak_bytes = 77;
  m.detail["note"] = "kept";
  m.power_mode.mode_id = 3;
  m.power_mode.emc_hz = 2133000000;
  const nlohmann::json j = m;
  const auto back = repeat_from_json(j, "r.json");
  EXPECT_EQ(back.actions, m.actions);
  EXPECT_DOUBLE_EQ(back.latency[0].total_ms, 12.5);
  EXPECT_EQ(back.weights_before[0].resident_bytes, 250u);
  EXPECT_EQ(*back.gpu_used_peak_bytes, 77u);
  EXPECT_FALSE(back.power->idle_watts);
  EXPECT_EQ(back.detail["note"], "kept");
  EXPECT_EQ(back.power_mode.mode_id, 3);
  EXPECT_EQ(back.power_mode.emc_hz, 2133000000u);
  EXPECT_DOUBLE_EQ(resident_fraction(back.weights_before), 0.25);
  auto broken = j;
  broken.erase("vm_hwm_bytes");
  EXPECT_NE(error_of([&] { repeat_from_json(broken, "r.json"); }).find("r.json: not a bench"),
            std::string::npos);
  broken = j;
  broken["actions"] = {1};
  EXPECT_NE(error_of([&] {
              repeat_from_json(broken, "r.json");
            }).find("r.json: expected one action per step (3), found 1"),
            std::string::npos);
}

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> fields;
  std::string field;
  bool quoted = false;
  for (char c : line) {
    if (c == '"') {
      quoted = !quoted;
    } else if (c == ',' && !quoted) {
      fields.push_back(field);
      field.clear();
    } else {
      field += c;
    }
  }
  fields.push_back(field);
  return fields;
}

TEST(Report, PowerAbsentNotZeroAndEveryRowHasEveryColumn) {
  Configuration config;
  config.backbone = {"odd, label", "llm.gguf", "vision.gguf"};
  const auto s = summarize(config, 1.0, {repeat(10, {1, 2}, 1.0)}, 0.01);
  const std::string csv = summary_csv({s});
  std::istringstream lines(csv);
  std::string header, row, extra;
  std::getline(lines, header);
  std::getline(lines, row);
  EXPECT_FALSE(std::getline(lines, extra));
  const auto names = split(header), values = split(row);
  ASSERT_EQ(names.size(), values.size()) << csv;
  const auto value = [&](const std::string& name) {
    for (size_t i = 0; i < names.size(); ++i)
      if (names[i] == name) return values[i];
    return std::string("(no column ") + name + ")";
  };
  EXPECT_EQ(value("backbone"), "odd, label");
  EXPECT_EQ(value("mean_power_w"), "absent");
  EXPECT_EQ(value("energy_per_step_j"), "absent");
  EXPECT_EQ(value("gpu_used_peak_bytes"), "absent");
  EXPECT_EQ(value("size_bytes"), "1000");
  EXPECT_EQ(value("step_ms"), "10.0000");
  EXPECT_EQ(value("generation_ms"), "");  // no generation step in this record
  EXPECT_EQ(value("power_mode"), "unknown");
  EXPECT_EQ(value("emc_mhz"), "unknown");
  const std::string table = format_table({s});
  EXPECT_NE(table.find("power mode"), std::string::npos) << table;
  EXPECT_NE(table.find("absent"), std::string::npos) << table;
  EXPECT_EQ(table.find(" 0.00 "), std::string::npos) << table;
  const std::string phases = phases_csv({s});
  EXPECT_EQ(std::count(phases.begin(), phases.end(), '\n'), 1 + 4 * 8) << phases;
  const auto json = bench_json(BenchInfo{}, {s});
  EXPECT_TRUE(json["configs"][0]["mean_power_w"].is_null());
  EXPECT_FALSE(json["configs"][0]["idle_subtracted"].get<bool>());
}

// The real driver on the tiny backbone over the shipped episode's first frames, with the power
// sensor read from a constructed INA3221 hwmon tree (VDD_IN at 5 V x 1 A = 5 W).
TEST(Replay, MeasuresTheDriverWithTelemetry) {
  const auto files = test::tiny_backbone();
  const std::string root = test::scratch_dir("bench/sysfs");
  const std::string hwmon = root + "/sys/bus/i2c/drivers/ina3221/1-0040/hwmon/hwmon2";
  std::filesystem::create_directories(hwmon);
  write_file_atomic(hwmon + "/in1_label", "VDD_IN\n");
  write_file_atomic(hwmon + "/in1_input", "5000\n");
  write_file_atomic(hwmon + "/curr1_input", "1000\n");
  std::filesystem::create_directories(root + "/var/lib/nvpmodel");
  std::filesystem::create_directories(root + "/etc");
  write_file_atomic(root + "/var/lib/nvpmodel/status", "pmode:0001 fmode:quiet\n");
  write_file_atomic(root + "/etc/nvpmodel.conf", "< POWER_MODEL ID=1 NAME=15W >\n");

  auto llm = LanguageModel::load(files.llm_path, {});
  auto vision = VisionEncoder::load(files.vision_path);
  DriverOptions driver_options;
  driver_options.constrain_to_actions = true;
  driver_options.max_chunk_actions = 4;
  auto driver = Driver::create(*vision, *llm, driver_options);
  const eval::FrameDirectory frames(EDGEVLN_BENCH_EPISODE);
  ReplayOptions options;
  options.max_frames = 5;
  options.idle_seconds = 0.05;
  options.sensors.root = root;
  options.sensors.try_tegrastats = false;
  options.sensors.nvml_library = "libedgevln-no-such-nvml.so";
  const std::vector<telemetry::FileResidency> before = {
      telemetry::file_residency(files.llm_path), telemetry::file_residency(files.vision_path)};
  const auto m = measure_replay(*driver, frames, before, options);

  EXPECT_EQ(m.steps, 5u);
  EXPECT_EQ(m.actions.size(), 5u);
  const auto& all = m.latency[static_cast<size_t>(Category::kAll)];
  EXPECT_EQ(all.steps, 5u);
  EXPECT_EQ(m.latency[static_cast<size_t>(Category::kGeneration)].steps +
                m.latency[static_cast<size_t>(Category::kBuffered)].steps,
            5u);
  EXPECT_GE(m.latency[static_cast<size_t>(Category::kWindowBoundary)].steps, 1u);  // step 0
  EXPECT_GT(all.total_ms, 0);
  double phases = all.untimed_ms;
  for (double ms : all.phase_ms) phases += ms;
  EXPECT_NEAR(phases, all.total_ms, 1e-6 * all.total_ms);
  EXPECT_EQ(m.detail["steps"].size(), 5u);
  EXPECT_EQ(m.power_mode.mode_id, 1);
  EXPECT_EQ(m.power_mode.mode_name, "15W");

  ASSERT_TRUE(m.power.has_value());
  EXPECT_EQ(m.power->sensor, "ina3221");
  EXPECT_EQ(m.power->channel, "VDD_IN");
  EXPECT_NEAR(m.power->mean_watts, 5.0, 1e-9);
  ASSERT_TRUE(m.power->idle_watts.has_value());
  EXPECT_NEAR(*m.power->idle_watts, 5.0, 1e-9);
  EXPECT_NEAR(m.power->joules, 5.0 * m.power->seconds, 1e-9);
  EXPECT_LE(m.power->seconds, m.replay_seconds + 0.5);
  EXPECT_FALSE(m.detail["power"]["idle_subtracted"].get<bool>());

  ASSERT_EQ(m.weights_after.size(), 2u);
  EXPECT_EQ(m.weights_after[0].bytes, file_size(files.llm_path));
  EXPECT_GE(m.vm_hwm_bytes, m.vm_rss_bytes);
  EXPECT_GE(m.system_used_peak_bytes, m.system_used_before_bytes);
  EXPECT_GT(m.observation_bytes, 5u * 160 * 120 * 3);
  const bool gpu = !telemetry::read_gpu_memory().empty();
  EXPECT_EQ(m.gpu_used_peak_bytes.has_value(), gpu);
}

}  // namespace
}  // namespace edgevln::bench
