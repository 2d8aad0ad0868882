#include "eval/frame-directory.h"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>

#include <edgevln/recorded-frames.h>

#include "common/atomic-file.h"
#include "vision/image-io.h"

namespace edgevln::eval {

namespace {

std::string frame_name(size_t index) {
  char name[32];
  std::snprintf(name, sizeof(name), "%06zu.png", index);
  return name;
}

nlohmann::json parse_json(const std::string& text, const std::string& what) {
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    throw Error(what + ": not valid JSON (" + e.what() + ")");
  }
}

}  // namespace

FrameDirectory::FrameDirectory(const std::string& dir) : dir_(dir) {
  if (!std::filesystem::is_directory(dir))
    throw Error(dir + ": not a frame directory (expected frames/, poses.jsonl, meta.json)");
  const std::string meta_path = dir + "/meta.json";
  if (std::filesystem::exists(meta_path)) {
    const auto meta = parse_json(read_file(meta_path), meta_path);
    instruction_ = meta.value("instruction", std::string());
  }
  const std::string poses_path = dir + "/poses.jsonl";
  if (std::filesystem::exists(poses_path)) {
    std::ifstream in(poses_path);
    std::string line;
    for (int number = 1; std::getline(in, line); ++number) {
      if (line.empty()) continue;
      const std::string where = poses_path + ":" + std::to_string(number);
      const auto j = parse_json(line, where);
      Frame frame;
      frame.timestamp_s = j.value("timestamp_s", 0.0);
      if (j.contains("camera_to_world")) {
        const auto& m = j["camera_to_world"];
        if (!m.is_array() || m.size() != 16)
          throw Error(where + ": camera_to_world: expected 16 numbers (row-major 4x4)");
        for (size_t i = 0; i < 16; ++i) frame.pose.m[i] = m[i].get<float>();
        frame.has_pose = true;
      }
      if (j.contains("intrinsics")) {
        const auto& k = j["intrinsics"];
        frame.intrinsics = {k.at("fx").get<float>(), k.at("fy").get<float>(),
                            k.at("cx").get<float>(), k.at("cy").get<float>()};
      }
      frames_.push_back(frame);
    }
  } else {
    for (size_t i = 0; std::filesystem::exists(dir + "/frames/" + frame_name(i)); ++i)
      frames_.push_back(Frame{});
  }
  if (frames_.empty()) throw Error(dir + ": no frames (expected frames/000000.png ...)");
}

Observation FrameDirectory::load(size_t index) const {
  const Frame& frame = frames_.at(index);
  Observation o;
  o.rgb = vision::load_image(dir_ + "/frames/" + frame_name(index));
  const std::string depth_path = dir_ + "/depth/" + frame_name(index);
  if (std::filesystem::exists(depth_path)) {
    o.depth = vision::decode_depth_png_mm(read_file(depth_path), depth_path);
    o.has_depth = true;
  }
  o.has_pose = frame.has_pose;
  o.camera_to_world = frame.pose;
  o.intrinsics = frame.intrinsics;
  return o;
}

namespace {

// The public face of eval::FrameDirectory.
class RecordedFramesImpl final : public RecordedFrames {
 public:
  explicit RecordedFramesImpl(const std::string& dir) : frames_(dir) {}
  size_t size() const override { return frames_.size(); }
  const std::string& instruction() const override { return frames_.instruction(); }
  Observation load(size_t index) const override {
    if (index >= frames_.size())
      throw Error(frames_.path() + ": frame " + std::to_string(index) + " asked for, expected 0.." +
                  std::to_string(frames_.size() - 1));
    return frames_.load(index);
  }

 private:
  eval::FrameDirectory frames_;
};

}  // namespace

}  // namespace edgevln::eval

namespace edgevln {

std::unique_ptr<RecordedFrames> RecordedFrames::open(const std::string& dir) {
  return std::make_unique<eval::RecordedFramesImpl>(dir);
}

}  // namespace edgevln
