// A frame directory that disagrees with itself, or holds poses the pruning cannot use, is
// refused when it is opened, naming the file and the field.
#include <gtest/gtest.h>

#include <edgevln/recorded-frames.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <sstream>

#include "common/atomic-file.h"
#include "edgevln/edgevln.h"

namespace edgevln::eval {
namespace {

namespace fs = std::filesystem;

// A copy of the shipped bench episode, edited by `edit`.
std::string copy_of_bench_episode(const std::string& name,
                                  const std::function<void(const std::string&)>& edit) {
  const char* t = std::getenv("EDGEVLN_TEST_TMP");
  const std::string dir = std::string(t ? t : "/tmp") + "/frame-directory/" + name;
  fs::remove_all(dir);
  fs::create_directories(fs::path(dir).parent_path());
  fs::copy(EDGEVLN_BENCH_EPISODE, dir, fs::copy_options::recursive);
  edit(dir);
  return dir;
}

std::string opening_error(const std::string& dir) {
  try {
    RecordedFrames::open(dir);
  } catch (const Error& e) {
    return e.what();
  }
  return "opened";
}

// Rewrites poses.jsonl with `edit` applied to line `index` (0-based).
void edit_pose(const std::string& dir, size_t index,
               const std::function<void(nlohmann::json&)>& edit) {
  std::istringstream in(read_file(dir + "/poses.jsonl"));
  std::string out, line;
  for (size_t k = 0; std::getline(in, line); ++k) {
    nlohmann::json j = nlohmann::json::parse(line);
    if (k == index) edit(j);
    out += j.dump() + "\n";
  }
  write_file_atomic(dir + "/poses.jsonl", out);
}

TEST(FrameDirectory, TheShippedEpisodeOpens) {
  EXPECT_EQ(opening_error(copy_of_bench_episode("intact", [](const std::string&) {})), "opened");
}

TEST(FrameDirectory, CountsThatDisagreeAreRefused) {
  const std::string count = copy_of_bench_episode("count", [](const std::string& dir) {
    nlohmann::json meta = nlohmann::json::parse(read_file(dir + "/meta.json"));
    meta["frame_count"] = 88;
    write_file_atomic(dir + "/meta.json", meta.dump());
  });
  EXPECT_EQ(opening_error(count),
            count + "/meta.json: frame_count is 88, but " + count + "/poses.jsonl holds 89 frames");
  const std::string short_poses = copy_of_bench_episode("short-poses", [](const std::string& dir) {
    const std::string text = read_file(dir + "/poses.jsonl");
    write_file_atomic(dir + "/poses.jsonl", text.substr(0, text.rfind('\n', text.size() - 2) + 1));
    nlohmann::json meta = nlohmann::json::parse(read_file(dir + "/meta.json"));
    meta.erase("frame_count");
    write_file_atomic(dir + "/meta.json", meta.dump());
  });
  EXPECT_EQ(opening_error(short_poses),
            short_poses + "/poses.jsonl: 88 poses for the 89 frames in " + short_poses + "/frames");
  const std::string missing = copy_of_bench_episode(
      "missing-frame", [](const std::string& dir) { fs::remove(dir + "/frames/000040.png"); });
  EXPECT_EQ(
      opening_error(missing),
      missing +
          "/frames/000040.png: missing or not a regular file (the directory lists 89 frames)");
}

TEST(FrameDirectory, PosesAndIntrinsicsThePruningCannotUseAreRefused) {
  const std::string focal = copy_of_bench_episode("zero-focal", [](const std::string& dir) {
    edit_pose(dir, 5, [](nlohmann::json& j) { j["intrinsics"]["fx"] = 0; });
  });
  EXPECT_NE(opening_error(focal).find("poses.jsonl:6: intrinsics: focal lengths fx 0.000000"),
            std::string::npos)
      << opening_error(focal);
  const std::string text = copy_of_bench_episode("text-pose", [](const std::string& dir) {
    edit_pose(dir, 2, [](nlohmann::json& j) { j["camera_to_world"][7] = "1.25"; });
  });
  EXPECT_NE(opening_error(text).find("poses.jsonl:3: camera_to_world[7]: expected a number"),
            std::string::npos)
      << opening_error(text);
  const std::string no_cy = copy_of_bench_episode("no-cy", [](const std::string& dir) {
    edit_pose(dir, 0, [](nlohmann::json& j) { j["intrinsics"].erase("cy"); });
  });
  EXPECT_NE(opening_error(no_cy).find("poses.jsonl:1: intrinsics: missing \"cy\""),
            std::string::npos)
      << opening_error(no_cy);
}

TEST(FrameDirectory, AFrameThatFailsItsCrcIsAnErrorNamingIt) {
  const std::string dir = copy_of_bench_episode("bad-crc", [](const std::string& d) {
    std::string png = read_file(d + "/frames/000007.png");
    const size_t idat = png.find("IDAT");
    png[idat + 12] = static_cast<char>(png[idat + 12] ^ 0x10);
    write_file_atomic(d + "/frames/000007.png", png);
  });
  const auto frames = RecordedFrames::open(dir);
  EXPECT_NO_THROW(frames->load(6));
  try {
    frames->load(7);
    FAIL() << "a frame with a bad CRC was loaded";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(dir + "/frames/000007.png: PNG chunk IDAT"),
              std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace edgevln::eval
