// The real `edgevln` executable on bad input: one clear error line, exit status 1, no crash.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <sstream>

#include "cli/cli-support.h"
#include "common/atomic-file.h"
#include "eval/results.h"
#include "model/gguf-file.h"
#include "telemetry/gpu-memory.h"
#include "telemetry/sensor-detect.h"
#include "test-support.h"

using edgevln::test::CliRun;
using edgevln::test::expect_clean_failure;
using edgevln::test::run;

TEST(Cli, InspectDescribesAPairThatFits) {
  const auto files = edgevln::test::tiny_backbone();
  const CliRun r = run("inspect " + files.llm_path + " " + files.vision_path);
  EXPECT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("fit (16 tokens of 256 per frame)"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("llm.ffn"), std::string::npos);
  EXPECT_NE(r.output.find("STOP=50669"), std::string::npos);
}

TEST(Cli, InspectNamesTheBadFile) {
  const auto dir = edgevln::test::scratch_dir("cli-bad");
  expect_clean_failure(run("inspect " + dir + "/absent.gguf"), dir + "/absent.gguf: cannot open");
  const auto files = edgevln::test::tiny_backbone();
  const std::string whole = edgevln::read_file(files.vision_path);
  edgevln::write_file_atomic(dir + "/cut.gguf", whole.substr(0, whole.size() / 2));
  expect_clean_failure(run("inspect " + dir + "/cut.gguf"), dir + "/cut.gguf: truncated");
  edgevln::write_file_atomic(dir + "/junk.gguf", std::string(1000, 'x'));
  expect_clean_failure(run("inspect " + dir + "/junk.gguf"), "not a GGUF file");
}

// Hostile numbers and file kinds: clear errors before any ggml graph or blocking open.
TEST(Cli, HugeCountsAndNonRegularFilesFailCleanly) {
  const auto files = edgevln::test::tiny_backbone();
  const auto dir = edgevln::test::scratch_dir("cli-hostile");
  const std::string model = " --model " + files.llm_path + " --vision " + files.vision_path;
  const std::string frames = std::string(" --frames ") + EDGEVLN_BENCH_EPISODE;
  expect_clean_failure(
      run("run" + model + frames + " --threads 100000"),
      "--threads: found 100000, expected 0 (every CPU this process may use) to 512");
  expect_clean_failure(run("run" + model + frames + " --context 1000000000"),
                       "--context 1000000000 exceeds the model's trained context, "
                       "qwen2.context_length = 32768");
  const std::string fifo = dir + "/pipe";
  std::filesystem::remove(fifo);
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  expect_clean_failure(run("inspect " + fifo),
                       fifo + ": is a FIFO (named pipe), expected a regular file");
  expect_clean_failure(run("eval --agent forward --episodes " + fifo + " --out " + dir + "/run"),
                       fifo + ": is a FIFO");
  CliRun r = run("episodes --split val_unseen --count 1 --seed 0 --out " + dir + "/ep.json.gz");
  ASSERT_EQ(r.status, 0) << r.output;
  r = run("eval --agent forward --episodes " + dir + "/ep.json.gz --out " + dir + "/run");
  ASSERT_EQ(r.status, 0) << r.output;
  expect_clean_failure(run("report " + dir + "/run --out " + fifo),
                       fifo + ": is a FIFO (named pipe); outputs are written as regular files");
  struct stat st {};
  ASSERT_EQ(::lstat(fifo.c_str(), &st), 0);
  EXPECT_TRUE(S_ISFIFO(st.st_mode)) << "the FIFO was replaced";
  expect_clean_failure(run("report " + dir + "/run --out /dev/null"), "character device");
}

TEST(Cli, WrongRolesAndCorruptImagesFailCleanly) {
  const auto files = edgevln::test::tiny_backbone();
  const auto dir = edgevln::test::scratch_dir("cli-bad-image");
  edgevln::write_file_atomic(dir + "/broken.jpg", std::string("\xFF\xD8\xFF\xE0garbage", 11));
  expect_clean_failure(
      run("encode --vision " + files.vision_path + " --image " + dir + "/broken.jpg"),
      dir + "/broken.jpg");
  expect_clean_failure(run("encode --vision " + files.llm_path + " --image " + dir + "/broken.jpg"),
                       "expected 'clip'");
  expect_clean_failure(run("turn --model " + files.vision_path + " --vision " + files.vision_path +
                           " --instruction go --image " + dir + "/broken.jpg"),
                       "expected 'qwen2'");
  expect_clean_failure(run("synth --preset huge --out " + dir), "unknown preset 'huge'");
  expect_clean_failure(run("synth --ffn-type q9 --out " + dir), "--ffn-type: unknown");
}

// The driver in closed loop through the real CLI: episodes, a recorded frame directory, its
// replay, and `eval --agent driver` on the simulator.
TEST(Cli, DriverRunsRecordedFramesAndClosedLoop) {
  const auto files = edgevln::test::tiny_backbone();
  const auto dir = edgevln::test::scratch_dir("cli-driver");
  const std::string model = " --model " + files.llm_path + " --vision " + files.vision_path;
  std::filesystem::remove_all(dir + "/rec");
  std::filesystem::remove_all(dir + "/eval");
  CliRun r = run("episodes --split val_unseen --count 2 --seed 4 --out " + dir + "/ep.json.gz");
  ASSERT_EQ(r.status, 0) << r.output;
  r = run("record --episodes " + dir +
          "/ep.json.gz --episode-id 1 --max-frames 12 --width 160 "
          "--height 120 --out " +
          dir + "/rec");
  ASSERT_EQ(r.status, 0) << r.output;
  r = run("run" + model + " --constrain --frames " + dir + "/rec --out " + dir + "/steps.jsonl");
  ASSERT_EQ(r.status, 0) << r.output;
  const std::string steps = edgevln::read_file(dir + "/steps.jsonl");
  EXPECT_NE(steps.find("\"generated\":true"), std::string::npos) << steps;
  EXPECT_NE(steps.find("\"window_start\":true"), std::string::npos);
  // F32 attention is a driver option: the same frames give a step per frame.
  r = run("run" + model + " --constrain --exact-attention --frames " + dir + "/rec --out " + dir +
          "/steps-exact.jsonl");
  ASSERT_EQ(r.status, 0) << r.output;
  const std::string exact_steps = edgevln::read_file(dir + "/steps-exact.jsonl");
  EXPECT_EQ(std::count(exact_steps.begin(), exact_steps.end(), '\n'),
            std::count(steps.begin(), steps.end(), '\n'));
  const std::string eval_command = "eval --episodes " + dir + "/ep.json.gz --agent driver" + model +
                                   " --constrain --limit 1 --width 160 --height 120 " +
                                   "--steps --out " + dir + "/eval";
  r = run(eval_command);
  ASSERT_EQ(r.status, 0) << r.output;
  const auto results = edgevln::eval::read_results_file(dir + "/eval/results.jsonl", false);
  ASSERT_EQ(results.size(), 1u);
  // --steps: the episode's driver steps, in order, one per action the evaluator recorded.
  const std::string steps_path =
      dir + "/eval/steps/" + std::to_string(results[0].episode_id) + ".jsonl";
  const std::string episode_steps = edgevln::read_file(steps_path);
  std::istringstream step_lines(episode_steps);
  std::vector<int> stepped_actions;
  int calls = 0, with_margin = 0;
  for (std::string line; std::getline(step_lines, line);) {
    const auto step = nlohmann::json::parse(line);
    EXPECT_EQ(step["step"].get<int>(), static_cast<int>(stepped_actions.size()));
    stepped_actions.push_back(step["action"].get<int>());
    if (step["generated"].get<bool>()) {
      ++calls;
      with_margin += step.contains("decision_margin");
    }
  }
  EXPECT_EQ(stepped_actions, results[0].actions);
  EXPECT_GT(calls, 0);
  EXPECT_EQ(with_margin, calls) << episode_steps;
  // A resumed run skips the finished episode and leaves its steps file alone: a rerun of the
  // episode would write the same bytes, but through a new file (an atomic replace).
  struct stat before {};
  ASSERT_EQ(::stat(steps_path.c_str(), &before), 0);
  r = run(eval_command);
  ASSERT_EQ(r.status, 0) << r.output;
  struct stat after {};
  ASSERT_EQ(::stat(steps_path.c_str(), &after), 0);
  EXPECT_EQ(after.st_ino, before.st_ino) << "the finished episode's steps were written again";
  EXPECT_EQ(edgevln::read_file(steps_path), episode_steps);
  expect_clean_failure(
      run("eval --episodes " + dir + "/ep.json.gz --agent forward --steps --out " + dir + "/e5"),
      "--steps: only --agent driver has steps to write, not forward");
  expect_clean_failure(run("run" + model + " --frames " + dir + "/nowhere"),
                       "not a frame directory");
  expect_clean_failure(
      run("eval --episodes " + dir + "/ep.json.gz --agent driver --out " + dir + "/e2"),
      "--model and --vision are required");
  // The expert's tolerance reaches it through the baseline agents, and only it.
  for (const char* run_dir : {"/expert", "/straighter"}) std::filesystem::remove_all(dir + run_dir);
  r = run("eval --episodes " + dir + "/ep.json.gz --agent expert --out " + dir + "/expert");
  ASSERT_EQ(r.status, 0) << r.output;
  r = run("eval --episodes " + dir + "/ep.json.gz --agent expert --expert-tolerance 0.75 --out " +
          dir + "/straighter");
  ASSERT_EQ(r.status, 0) << r.output;
  const auto straighter =
      edgevln::eval::read_results_file(dir + "/straighter/results.jsonl", false);
  const auto closest = edgevln::eval::read_results_file(dir + "/expert/results.jsonl", false);
  ASSERT_EQ(straighter.size(), 2u);
  ASSERT_EQ(closest.size(), 2u);
  for (size_t k = 0; k < 2; ++k) {
    EXPECT_TRUE(straighter[k].success);
    EXPECT_NE(straighter[k].actions, closest[k].actions) << "the tolerance changed nothing";
  }
  expect_clean_failure(
      run("eval --episodes " + dir + "/ep.json.gz --agent random --expert-tolerance 0.75 --out " +
          dir + "/e3"),
      "applies to --agent expert only");
  r = run("eval --episodes " + dir + "/ep.json.gz --agent expert --expert-tolerance 0.25 --out " +
          dir + "/e4");
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("--expert-tolerance: Value 0.25 not in range"), std::string::npos)
      << r.output;
}

// A trained file's edgevln.driver.* keys (here set with quantize --override-kv) are the
// decoding defaults of every command that runs it; flags still override them.
TEST(Cli, AnswerDecodingComesFromTheModelFileUnlessAFlagSetsIt) {
  const auto files = edgevln::test::tiny_backbone();
  const auto dir = edgevln::test::scratch_dir("cli-decoding");
  std::filesystem::remove_all(dir + "/rec");
  CliRun r = run("episodes --split val_unseen --count 1 --seed 4 --out " + dir + "/ep.json.gz");
  ASSERT_EQ(r.status, 0) << r.output;
  r = run("record --episodes " + dir + "/ep.json.gz --episode-id 1 --max-frames 5 --width 160 " +
          "--height 120 --out " + dir + "/rec");
  ASSERT_EQ(r.status, 0) << r.output;
  const std::string plain = dir + "/plain.gguf", keyed = dir + "/keyed.gguf";
  ASSERT_EQ(run("quantize " + files.llm_path + " " + plain + " --type q8_0").status, 0);
  r = run("quantize " + files.llm_path + " " + keyed +
          " --type q8_0 --override-kv edgevln.driver.constrain_to_actions=bool:true"
          " --override-kv edgevln.driver.min_chunk_actions=int:4"
          " --override-kv edgevln.driver.max_chunk_actions=int:4");
  ASSERT_EQ(r.status, 0) << r.output;
  // The step logs without their timings.
  const auto steps = [&](const std::string& llm, const std::string& flags) {
    const std::string out = dir + "/steps.jsonl";
    const CliRun s = run("run --model " + llm + " --vision " + files.vision_path + " --frames " +
                         dir + "/rec --threads 1 --out " + out + " " + flags);
    EXPECT_EQ(s.status, 0) << s.output;
    std::vector<nlohmann::json> lines;
    std::istringstream in(edgevln::read_file(out));
    for (std::string line; std::getline(in, line);) {
      lines.push_back(nlohmann::json::parse(line));
      lines.back().erase("ms");
    }
    return lines;
  };
  const auto from_keys = steps(keyed, "");
  ASSERT_EQ(from_keys.size(), 5u);
  for (const auto& s : from_keys) {
    if (s["generated"].get<bool>()) {
      EXPECT_EQ(s["chunk"].size(), 4u) << s.dump();
    }
  }
  EXPECT_EQ(from_keys, steps(plain, "--constrain --min-chunk 4 --max-chunk 4"));
  // The grammar's 5 logits alone, or llama.cpp's whole head: the same steps, margins included.
  EXPECT_EQ(from_keys, steps(keyed, "--full-head"));
  const auto unconstrained = steps(plain, "");
  EXPECT_NE(from_keys, unconstrained);
  EXPECT_EQ(steps(keyed, "--no-constrain"), unconstrained);
  EXPECT_EQ(steps(keyed, "--min-chunk 2 --max-chunk 3"),
            steps(plain, "--constrain --min-chunk 2 --max-chunk 3"));
  expect_clean_failure(run("run --model " + keyed + " --vision " + files.vision_path +
                           " --frames " + dir + "/rec --max-chunk 2"),
                       "chunk lengths 4..2 (--min-chunk/--max-chunk, else " + keyed +
                           "'s edgevln.driver.min_chunk_actions");
}

// `edgevln whiten-vision` on frames of the episodes' houses: the file it writes loads and
// pairs with the LLM, and bad input names the problem and writes nothing.
TEST(Cli, WhitenVisionWritesALoadableTower) {
  const auto files = edgevln::test::tiny_backbone();
  const auto dir = edgevln::test::scratch_dir("cli-whiten");
  std::filesystem::remove(dir + "/vision.gguf");
  CliRun r = run("episodes --split train --count 3 --seed 2 --out " + dir + "/ep.json.gz");
  ASSERT_EQ(r.status, 0) << r.output;
  r = run("whiten-vision --vision " + files.vision_path + " --episodes " + dir +
          "/ep.json.gz --poses-per-house 6 --out " + dir + "/vision.gguf");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("whitened over"), std::string::npos) << r.output;
  r = run("inspect " + files.llm_path + " " + dir + "/vision.gguf");
  EXPECT_EQ(r.status, 0) << r.output;
  const edgevln::model::GgufFile whitened(dir + "/vision.gguf");
  EXPECT_NE(whitened.get_string("edgevln.vision.whitening").find("6 poses in each of"),
            std::string::npos);
  EXPECT_EQ(whitened.find_tensor("mm.2.weight")->type, GGML_TYPE_F32);
  expect_clean_failure(run("whiten-vision --vision " + files.vision_path + " --episodes " + dir +
                           "/nowhere.json.gz --out " + dir + "/never.gguf"),
                       "nowhere.json.gz");
  expect_clean_failure(run("whiten-vision --vision " + files.vision_path + " --episodes " + dir +
                           "/ep.json.gz --out " + files.vision_path),
                       "--out must differ from --vision");
  EXPECT_FALSE(std::filesystem::exists(dir + "/never.gguf"));
}

namespace {

std::vector<std::string> csv_lines(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

std::vector<std::string> csv_fields(const std::string& line) {
  std::vector<std::string> fields;
  std::istringstream in(line);
  for (std::string field; std::getline(in, field, ',');) fields.push_back(field);
  if (!line.empty() && line.back() == ',') fields.emplace_back();
  return fields;
}

bool power_sensor_present() {
  for (const auto& s : edgevln::telemetry::detect_power_sensors().status)
    if (s.present) return true;
  return false;
}

}  // namespace

// `edgevln bench` through the real binary: the shipped episode (default --frames), cut to 6
// frames, 3 configurations x 2 repeats, each repeat in its own child process, with an action
// period for the pipelined strategy to work in.
TEST(Cli, BenchSweepsConfigurationsWithRepeats) {
  const auto files = edgevln::test::tiny_backbone();
  const auto dir = edgevln::test::scratch_dir("cli-bench");
  std::filesystem::remove_all(dir + "/out");
  const CliRun r = run("bench --model " + files.llm_path + " --vision " + files.vision_path +
                       " --strategy fast,faithful,pipelined --repeats 2 --max-frames 6"
                       " --idle-seconds 0.2 --action-period-ms 20"
                       " --constrain --max-chunk 4 --threads 2 --out " +
                       dir + "/out");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("[config 2/3, repeat 2/2] tiny-backbone faithful gpu0 stop-off: 6 steps"),
            std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("energy/step J"), std::string::npos) << r.output;
  const bool sensor = power_sensor_present();
  if (!sensor) {
    EXPECT_NE(r.output.find("power: absent ("), std::string::npos) << r.output;
  }

  const auto lines = csv_lines(edgevln::read_file(dir + "/out/bench.csv"));
  ASSERT_EQ(lines.size(), 4u);
  const std::vector<std::string> columns = {"config",
                                            "backbone",
                                            "llm",
                                            "vision",
                                            "strategy",
                                            "gpu_layers",
                                            "stop_head",
                                            "repeats",
                                            "steps",
                                            "generations",
                                            "window_boundaries",
                                            "buffered_steps",
                                            "size_bytes",
                                            "peak_rss_bytes",
                                            "peak_rss_repeat",
                                            "start_matched_idle",
                                            "idle_resident_fraction",
                                            "system_used_peak_bytes",
                                            "gpu_used_peak_bytes",
                                            "power_sensor",
                                            "mean_power_w",
                                            "idle_power_w",
                                            "energy_per_step_j",
                                            "step_ms",
                                            "generation_ms",
                                            "window_boundary_ms",
                                            "buffered_ms",
                                            "step_ms_min",
                                            "step_ms_max",
                                            "actions_consistent",
                                            "power_mode",
                                            "power_mode_id",
                                            "cpu_max_mhz",
                                            "gpu_mhz",
                                            "emc_mhz"};
  ASSERT_EQ(csv_fields(lines[0]), columns);
  const uint64_t weight_bytes =
      edgevln::file_size(files.llm_path) + edgevln::file_size(files.vision_path);
  for (size_t row = 1; row < lines.size(); ++row) {
    const auto values = csv_fields(lines[row]);
    ASSERT_EQ(values.size(), columns.size()) << lines[row];
    const auto value = [&](const std::string& name) {
      return values[std::find(columns.begin(), columns.end(), name) - columns.begin()];
    };
    EXPECT_EQ(value("strategy"),
              (std::vector<std::string>{"", "fast", "faithful", "pipelined"}[row]));
    EXPECT_EQ(value("stop_head"), "off");
    EXPECT_EQ(value("repeats"), "2");
    EXPECT_EQ(value("steps"), "6");
    EXPECT_EQ(std::stoi(value("generations")) + std::stoi(value("buffered_steps")), 6);
    EXPECT_EQ(value("size_bytes"), std::to_string(weight_bytes));
    // The child mapped the whole LLM and loaded the vision tower: its peak holds them.
    EXPECT_GE(std::stoull(value("peak_rss_bytes")), weight_bytes) << lines[row];
    EXPECT_EQ(value("actions_consistent"), "true");
    EXPECT_GT(std::stod(value("step_ms")), 0);
    if (!std::filesystem::exists("/var/lib/nvpmodel/status")) {  // not a Jetson
      EXPECT_EQ(value("power_mode"), "unknown");
    }
    if (!sensor) {
      EXPECT_EQ(value("power_sensor"), "absent");
      EXPECT_EQ(value("mean_power_w"), "absent");
      EXPECT_EQ(value("energy_per_step_j"), "absent");
    } else {
      EXPECT_GT(std::stod(value("mean_power_w")), 0);
    }
  }
  const auto phases = csv_lines(edgevln::read_file(dir + "/out/phases.csv"));
  EXPECT_EQ(phases.size(), 1u + 3 * 4 * 8);
  EXPECT_EQ(phases[0], "config,category,steps,phase,mean_ms");

  const auto json = nlohmann::json::parse(edgevln::read_file(dir + "/out/bench.json"));
  ASSERT_EQ(json["configs"].size(), 3u);
  EXPECT_EQ(json["frame_count"], 6);
  EXPECT_EQ(json["action_period_ms"], 20.0);
  for (const auto& config : json["configs"]) {
    ASSERT_EQ(config["repeats"].size(), 2u);
    EXPECT_EQ(config["repeats"][0]["actions"], config["repeats"][1]["actions"]);
    EXPECT_EQ(config["repeats"][0]["actions"].size(), 6u);
    EXPECT_EQ(config["repeats"][0]["detail"]["steps"].size(), 6u);
    EXPECT_EQ(config["mean_power_w"].is_null(), !sensor);
    EXPECT_FALSE(config["idle_subtracted"].get<bool>());
  }
  EXPECT_TRUE(std::filesystem::exists(dir + "/out/runs/config3-repeat2.json"));
}

TEST(Cli, BenchRejectsBadInputClearly) {
  const auto files = edgevln::test::tiny_backbone();
  const auto dir = edgevln::test::scratch_dir("cli-bench-bad");
  const std::string model = " --model " + files.llm_path + " --vision " + files.vision_path;
  expect_clean_failure(run("bench" + model + " --frames " + dir + "/nowhere"),
                       dir + "/nowhere: not a frame directory");
  expect_clean_failure(run("bench" + model + " --stop-head off,on"),
                       "--stop-head: 'on' is neither off, a kind");
  expect_clean_failure(run("bench" + model + " --strategy fast,slow"),
                       "--strategy: expected faithful, fast or pipelined, got 'slow'");
  expect_clean_failure(run("bench --model " + dir + "/absent.gguf --vision " + files.vision_path),
                       "LLM GGUF '" + dir + "/absent.gguf': no such file");
  expect_clean_failure(run("bench --vision " + files.vision_path),
                       "--vision given without --model");
  expect_clean_failure(run("bench"), "no backbone");
  const auto devices = edgevln::telemetry::backend_devices();
  if (std::none_of(devices.begin(), devices.end(), [](const auto& d) { return d.gpu; }))
    expect_clean_failure(run("bench" + model + " --gpu-layers 0,4"),
                         "--gpu-layers 4: this build has no GPU backend");
  // A file that is no GGUF fails in the parent, which reads each LLM's decoding keys first.
  std::filesystem::create_directories(dir + "/junk");
  edgevln::write_file_atomic(dir + "/junk/llm.gguf", std::string(1000, 'x'));
  const CliRun junk = run("bench --model " + dir + "/junk/llm.gguf --vision " + files.vision_path +
                          " --max-frames 2");
  expect_clean_failure(junk, dir + "/junk/llm.gguf: not a GGUF file");
  EXPECT_EQ(junk.output.find("[config 1/1"), std::string::npos) << junk.output;
  // A GGUF that is no LLM fails when the child loads it; the parent names the configuration.
  std::filesystem::create_directories(dir + "/swapped");
  std::filesystem::copy_file(files.vision_path, dir + "/swapped/llm.gguf",
                             std::filesystem::copy_options::overwrite_existing);
  const CliRun swapped = run("bench --model " + dir + "/swapped/llm.gguf --vision " +
                             files.vision_path + " --max-frames 2");
  expect_clean_failure(swapped, "is 'clip', expected 'qwen2'");
  EXPECT_NE(swapped.output.find(
                "swapped fast gpu0 stop-off, repeat 1: the child process exited with status 1"),
            std::string::npos)
      << swapped.output;
}

// `make demo`: the shipped reference model in closed loop (one episode here; the demo's own
// episodes file is written first so it is not generated in full).
TEST(Cli, DemoRunsTheShippedModelInClosedLoop) {
  std::filesystem::remove_all(edgevln::test::scratch_dir("cli-demo"));
  const auto dir = edgevln::test::scratch_dir("cli-demo");
  CliRun r =
      run("episodes --split val_unseen --count 1 --seed 0 --out " + dir + "/val_unseen.json.gz");
  ASSERT_EQ(r.status, 0) << r.output;
  r = run("demo --episodes 1 --threads 1 --out " + dir);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("data/reference-model/llm.gguf"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("driver            1"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("latency per step"), std::string::npos) << r.output;
  // The shipped stop head runs unless --no-stop-head.
  EXPECT_NE(
      r.output.find("stop head: " + std::string(EDGEVLN_REFERENCE_MODEL) + "/latte.gguf (latte)"),
      std::string::npos)
      << r.output;
  bool map = false;
  for (const auto& e : std::filesystem::directory_iterator(dir + "/val_unseen-first-1/maps"))
    map = map || e.path().extension() == ".png";
  EXPECT_TRUE(map);
  EXPECT_NE(r.output.find("decoding: constrained to the answer grammar, 4..4 actions"),
            std::string::npos)
      << r.output;
  // A model folder whose file keys ask for other chunk lengths is decoded with them.
  const std::string keyed = dir + "/keyed-model";
  std::filesystem::create_directories(keyed);
  std::filesystem::copy_file(std::string(EDGEVLN_REFERENCE_MODEL) + "/vision.gguf",
                             keyed + "/vision.gguf",
                             std::filesystem::copy_options::overwrite_existing);
  r = run(std::string("quantize ") + EDGEVLN_REFERENCE_MODEL + "/llm.gguf " + keyed +
          "/llm.gguf --policy custom --override-kv edgevln.driver.min_chunk_actions=int:1" +
          " --override-kv edgevln.driver.max_chunk_actions=int:2");
  ASSERT_EQ(r.status, 0) << r.output;
  const std::string keyed_out = dir + "/keyed-out";
  std::filesystem::create_directories(keyed_out);
  std::filesystem::copy_file(dir + "/val_unseen.json.gz", keyed_out + "/val_unseen.json.gz",
                             std::filesystem::copy_options::overwrite_existing);
  r = run("demo --model-dir " + keyed + " --episodes 1 --threads 1 --out " + keyed_out);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("driver            1"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("decoding: constrained to the answer grammar, 1..2 actions"),
            std::string::npos)
      << r.output;
  // That folder has no stop head: the demo says so and runs without one.
  EXPECT_NE(r.output.find("stop head: none"), std::string::npos) << r.output;
  const auto actions = [](const std::string& results) {
    return nlohmann::json::parse(edgevln::read_file(results + "/results.jsonl"))
        .at("actions")
        .get<std::string>();
  };
  r = run("demo --episodes 1 --threads 1 --no-stop-head --out " + dir);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("stop head: none"), std::string::npos) << r.output;
  const std::string plain = dir + "/val_unseen-first-1-no-stop-head";
  EXPECT_NE(actions(keyed_out + "/val_unseen-first-1-no-stop-head"), actions(plain));
  expect_clean_failure(run("demo --model-dir " + dir + "/nowhere --out " + dir), "nowhere");
}
