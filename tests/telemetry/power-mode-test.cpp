#include "telemetry/power-mode.h"

#include "temp-tree.h"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <nlohmann/json.hpp>

namespace edgevln::telemetry {
namespace {

// An Orin NX 16 GB in MAXN_SUPER as its files read: nvpmodel's status and config, two cores'
// cpufreq, the ga10b GPU's devfreq and the BPMP EMC clock.
void write_orin(const testing::TempTree& tree) {
  tree.write("/var/lib/nvpmodel/status", "pmode:0002 fmode:quiet\n");
  tree.write("/etc/nvpmodel.conf",
             "# < POWER_MODEL ID=id_num NAME=mode_name >\n"
             "< PARAM TYPE=CLOCK NAME=GPU >\n"
             "< POWER_MODEL ID=0 NAME=10W >\nCPU_ONLINE CORE_0 1\n"
             "< POWER_MODEL ID=1 NAME=15W >\n"
             "< POWER_MODEL ID=2 NAME=MAXN_SUPER >\nGPU MAX_FREQ -1\n"
             "< PM_CONFIG DEFAULT=2 >\n");
  tree.write("/sys/devices/system/cpu/cpu0/cpufreq/scaling_cur_freq", "1728000\n");
  tree.write("/sys/devices/system/cpu/cpu1/cpufreq/scaling_cur_freq", "729600\n");
  tree.write("/sys/devices/system/cpu/cpu0/cpufreq/scaling_governor", "schedutil\n");
  tree.write("/sys/class/devfreq/15340000.vic/cur_freq", "729600000\n");
  tree.write("/sys/class/devfreq/17000000.ga10b/cur_freq", "1173000000\n");
  tree.write("/sys/kernel/debug/bpmp/debug/clk/emc/rate", "3199000000\n");
}

PowerModeOptions options_for(const testing::TempTree& tree, std::string program = "") {
  PowerModeOptions options;
  options.root = tree.root();
  options.nvpmodel_program = std::move(program);
  return options;
}

TEST(PowerMode, ReadsAnOrinInMaxnSuper) {
  testing::TempTree tree;
  write_orin(tree);
  const PowerMode mode = read_power_mode(options_for(tree));
  ASSERT_TRUE(mode.mode_id.has_value());
  EXPECT_EQ(*mode.mode_id, 2);
  EXPECT_EQ(mode.mode_name, "MAXN_SUPER");
  EXPECT_EQ(mode.mode_source, "/var/lib/nvpmodel/status");
  EXPECT_EQ(mode.cpu_min_hz, 729600000u);
  EXPECT_EQ(mode.cpu_max_hz, 1728000000u);
  EXPECT_EQ(mode.cpu_governor, "schedutil");
  EXPECT_EQ(mode.gpu_hz, 1173000000u);  // the GPU, not the video engine beside it
  EXPECT_EQ(mode.gpu_device, "17000000.ga10b");
  EXPECT_EQ(mode.emc_hz, 3199000000u);
  EXPECT_EQ(power_mode_summary(mode),
            "MAXN_SUPER (mode 2); CPU 730-1728 MHz; GPU 1173 MHz; EMC 3199 MHz");
}

TEST(PowerMode, AMachineWithoutThemSaysUnknown) {
  testing::TempTree tree;
  tree.write("/sys/devices/system/cpu/cpu0/cpufreq/scaling_cur_freq", "3100000\n");
  const PowerMode mode = read_power_mode(options_for(tree, "edgevln-no-such-nvpmodel"));
  EXPECT_FALSE(mode.mode_id.has_value());
  EXPECT_FALSE(mode.gpu_hz.has_value());
  EXPECT_FALSE(mode.emc_hz.has_value());
  EXPECT_EQ(power_mode_summary(mode), "power mode unknown; CPU 3100 MHz; GPU unknown; EMC unknown");
  const nlohmann::json j = mode;
  EXPECT_EQ(j["mode"], "unknown");
  EXPECT_TRUE(j["mode_id"].is_null());
  EXPECT_EQ(j["gpu_device"], "unknown");
  EXPECT_TRUE(j["emc_mhz"].is_null());
  EXPECT_DOUBLE_EQ(j["cpu_max_mhz"].get<double>(), 3100.0);
}

TEST(PowerMode, MalformedFilesLeaveTheirFieldUnknown) {
  testing::TempTree tree;
  write_orin(tree);
  tree.write("/var/lib/nvpmodel/status", "garbage\n");
  tree.write("/sys/class/devfreq/17000000.ga10b/cur_freq", "fast\n");
  tree.write("/sys/kernel/debug/bpmp/debug/clk/emc/rate", "-1\n");
  const PowerMode mode = read_power_mode(options_for(tree));
  EXPECT_FALSE(mode.mode_id.has_value());
  EXPECT_EQ(mode.mode_name, "");
  EXPECT_FALSE(mode.gpu_hz.has_value());
  EXPECT_FALSE(mode.emc_hz.has_value());
  EXPECT_EQ(mode.cpu_max_hz, 1728000000u);
}

TEST(PowerMode, AModeMissingFromTheConfigKeepsItsNumber) {
  testing::TempTree tree;
  write_orin(tree);
  tree.write("/var/lib/nvpmodel/status", "pmode:0007\n");
  const PowerMode mode = read_power_mode(options_for(tree));
  EXPECT_EQ(mode.mode_id, 7);
  EXPECT_EQ(mode.mode_name, "");
  EXPECT_EQ(nlohmann::json(mode)["mode"], "unknown");
  EXPECT_EQ(power_mode_summary(mode).substr(0, 15), "unknown (mode 7");
}

TEST(PowerMode, AsksNvpmodelWhenTheStatusFileIsAbsent) {
  testing::TempTree tree;
  const std::string program = tree.write("/bin/nvpmodel",
                                         "#!/bin/sh\n[ \"$1\" = -q ] || exit 2\n"
                                         "echo 'NVPM WARN: fan mode is not set!'\n"
                                         "echo 'NV Power Mode: 15W'\necho 1\n");
  ASSERT_EQ(::chmod(program.c_str(), 0755), 0);
  const PowerMode mode = read_power_mode(options_for(tree, program));
  EXPECT_EQ(mode.mode_id, 1);
  EXPECT_EQ(mode.mode_name, "15W");
  EXPECT_EQ(mode.mode_source, program + " -q");

  int id = -1;
  std::string name;
  EXPECT_FALSE(parse_nvpmodel_query("NV Power Mode: MAXN\n", &id, &name));  // number missing
  EXPECT_TRUE(parse_nvpmodel_query("NV Power Mode: MAXN\n0\n", &id, &name));
  EXPECT_EQ(id, 0);
  EXPECT_EQ(name, "MAXN");
}

TEST(PowerMode, AFailingNvpmodelIsUnknown) {
  testing::TempTree tree;
  const std::string program = tree.write("/bin/nvpmodel",
                                         "#!/bin/sh\necho 'NV Power Mode: 15W'\n"
                                         "echo 1\nexit 1\n");
  ASSERT_EQ(::chmod(program.c_str(), 0755), 0);
  EXPECT_FALSE(read_power_mode(options_for(tree, program)).mode_id.has_value());
}

TEST(PowerMode, JsonRoundTrip) {
  testing::TempTree tree;
  write_orin(tree);
  const PowerMode mode = read_power_mode(options_for(tree));
  const PowerMode back = nlohmann::json(mode).get<PowerMode>();
  EXPECT_EQ(back.mode_id, mode.mode_id);
  EXPECT_EQ(back.mode_name, mode.mode_name);
  EXPECT_EQ(back.cpu_min_hz, mode.cpu_min_hz);
  EXPECT_EQ(back.cpu_max_hz, mode.cpu_max_hz);
  EXPECT_EQ(back.gpu_hz, mode.gpu_hz);
  EXPECT_EQ(back.emc_hz, mode.emc_hz);
  EXPECT_EQ(power_mode_summary(back), power_mode_summary(mode));
  EXPECT_THROW(nlohmann::json({{"mode", "x"}}).get<PowerMode>(), nlohmann::json::exception);
}

}  // namespace
}  // namespace edgevln::telemetry
