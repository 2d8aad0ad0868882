#include "eval/frame-directory.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>

#include <edgevln/recorded-frames.h>

#include "common/atomic-file.h"
#include "common/file-kind.h"
#include "vision/image-io.h"

namespace edgevln::eval {

namespace {

std::string frame_name(size_t index) {
  char name[32];
  std::snprintf(name, sizeof(name), "%06zu.png", index);
  return name;
}

// A number that fits a finite float, or an Error naming the field.
float finite_number(const nlohmann::json& value, const std::string& where) {
  if (!value.is_number())
    throw Error(where + ": expected a number, found " + value.dump().substr(0, 40));
  const double x = value.get<double>();
  if (!std::isfinite(x) || std::abs(x) > std::numeric_limits<float>::max())
    throw Error(where + ": expected a finite number, found " + value.dump());
  return static_cast<float>(x);
}

Intrinsics read_intrinsics(const nlohmann::json& k, const std::string& where) {
  const auto field = [&](const char* name) {
    if (!k.is_object() || !k.contains(name))
      throw Error(where + ": intrinsics: missing \"" + std::string(name) + "\"");
    return finite_number(k[name], where + ": intrinsics." + name);
  };
  const Intrinsics intrinsics{field("fx"), field("fy"), field("cx"), field("cy")};
  if (!(intrinsics.fx > 0) || !(intrinsics.fy > 0))
    throw Error(where + ": intrinsics: focal lengths fx " + std::to_string(intrinsics.fx) +
                ", fy " + std::to_string(intrinsics.fy) + ", expected > 0 pixels");
  return intrinsics;
}

int image_side(const nlohmann::json& meta, const char* name, const std::string& where) {
  if (!meta[name].is_number_unsigned() || meta[name].get<unsigned long long>() == 0 ||
      meta[name].get<unsigned long long>() > static_cast<unsigned long long>(vision::kMaxImageSide))
    throw Error(where + ": " + name + ": expected a whole number of pixels in 1.." +
                std::to_string(vision::kMaxImageSide) + ", found " + meta[name].dump());
  return meta[name].get<int>();
}

// meta.json's descriptive fields, where present, must describe what the readers assume.
void check_meta_fields(const nlohmann::json& meta, const std::string& where) {
  if (meta.contains("format") && meta["format"] != "edgevln-frames-v1")
    throw Error(where + ": format: found " + meta["format"].dump() +
                ", expected \"edgevln-frames-v1\"");
  if (meta.contains("depth_unit") && meta["depth_unit"] != "millimetre")
    throw Error(where + ": depth_unit: found " + meta["depth_unit"].dump() +
                ", expected \"millimetre\" (16-bit PNG samples)");
  if (meta.contains("depth_max_m") && !(finite_number(meta["depth_max_m"], where + ": depth_max_m") > 0))
    throw Error(where + ": depth_max_m: found " + meta["depth_max_m"].dump() + ", expected > 0");
  if (meta.contains("hfov_deg")) {
    const float hfov = finite_number(meta["hfov_deg"], where + ": hfov_deg");
    if (!(hfov > 0 && hfov < 180))
      throw Error(where + ": hfov_deg: found " + meta["hfov_deg"].dump() +
                  ", expected between 0 and 180 degrees");
  }
  if (meta.contains("intrinsics")) read_intrinsics(meta["intrinsics"], where);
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
  long long declared_count = -1;  // meta.json's frame_count, when it states one
  if (std::filesystem::exists(meta_path)) {
    const auto meta = parse_json(read_file(meta_path), meta_path);
    if (!meta.is_object()) throw Error(meta_path + ": expected a JSON object");
    if (meta.contains("instruction") && !meta["instruction"].is_string())
      throw Error(meta_path + ": instruction: expected a string");
    instruction_ = meta.value("instruction", std::string());
    check_meta_fields(meta, meta_path);
    if (meta.contains("width")) width_ = image_side(meta, "width", meta_path);
    if (meta.contains("height")) height_ = image_side(meta, "height", meta_path);
    if (meta.contains("frame_count")) {
      if (!meta["frame_count"].is_number_unsigned())
        throw Error(meta_path + ": frame_count: expected a whole number >= 0, found " +
                    meta["frame_count"].dump());
      declared_count = meta["frame_count"].get<long long>();
    }
  }
  const std::string poses_path = dir + "/poses.jsonl";
  if (std::filesystem::exists(poses_path)) {
    require_regular_input(poses_path);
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
        for (size_t i = 0; i < 16; ++i)
          frame.pose.m[i] =
              finite_number(m[i], where + ": camera_to_world[" + std::to_string(i) + "]");
        frame.has_pose = true;
      }
      if (j.contains("intrinsics")) frame.intrinsics = read_intrinsics(j["intrinsics"], where);
      if (j.contains("frame") && j["frame"] != frames_.size())
        throw Error(where + ": frame: found " + j["frame"].dump() + ", expected " +
                    std::to_string(frames_.size()) + " (one line per frame, in frame order)");
      if (j.contains("action") && !(j["action"].is_number_unsigned() && j["action"] <= 3))
        throw Error(where + ": action: found " + j["action"].dump() +
                    ", expected a VLN-CE action code 0..3");
      frames_.push_back(frame);
    }
  } else {
    for (size_t i = 0; std::filesystem::is_regular_file(dir + "/frames/" + frame_name(i)); ++i)
      frames_.push_back(Frame{});
  }
  if (frames_.empty()) throw Error(dir + ": no frames (expected frames/000000.png ...)");
  if (declared_count >= 0 && static_cast<size_t>(declared_count) != frames_.size())
    throw Error(meta_path + ": frame_count is " + std::to_string(declared_count) + ", but " +
                (std::filesystem::exists(poses_path) ? poses_path : dir + "/frames") + " holds " +
                std::to_string(frames_.size()) + " frames");
  size_t on_disk = 0;
  while (std::filesystem::is_regular_file(dir + "/frames/" + frame_name(on_disk))) ++on_disk;
  if (on_disk < frames_.size())
    throw Error(dir + "/frames/" + frame_name(on_disk) +
                ": missing or not a regular file (the directory lists " +
                std::to_string(frames_.size()) + " frames)");
  if (on_disk > frames_.size())
    throw Error(poses_path + ": " + std::to_string(frames_.size()) + " poses for the " +
                std::to_string(on_disk) + " frames in " + dir + "/frames");
  // Depth is optional, but a depth/ folder that has some frames' files must have all of them.
  size_t with_depth = 0;
  for (size_t i = 0; i < frames_.size(); ++i)
    with_depth += std::filesystem::exists(dir + "/depth/" + frame_name(i)) ? 1 : 0;
  if (with_depth > 0 && with_depth < frames_.size()) {
    size_t first_missing = 0;
    while (std::filesystem::exists(dir + "/depth/" + frame_name(first_missing))) ++first_missing;
    throw Error(dir + "/depth/" + frame_name(first_missing) + ": missing (depth/ holds " +
                std::to_string(with_depth) + " of the " + std::to_string(frames_.size()) +
                " frames' depth images)");
  }
  has_depth_ = with_depth > 0;
}

void FrameDirectory::require_meta_size(int width, int height, const std::string& path) const {
  if ((width_ && width != width_) || (height_ && height != height_))
    throw Error(path + ": " + std::to_string(width) + "x" + std::to_string(height) +
                " pixels, expected " + std::to_string(width_) + "x" + std::to_string(height_) +
                " (" + dir_ + "/meta.json width, height)");
}

Observation FrameDirectory::load(size_t index) const {
  const Frame& frame = frames_.at(index);
  Observation o;
  const std::string rgb_path = dir_ + "/frames/" + frame_name(index);
  o.rgb = vision::load_image(rgb_path);
  require_meta_size(o.rgb.width, o.rgb.height, rgb_path);
  if (has_depth_) {
    const std::string depth_path = dir_ + "/depth/" + frame_name(index);
    o.depth = vision::decode_depth_png_mm(read_file(depth_path), depth_path);
    o.has_depth = true;
    // The intrinsics are pixels of the depth image: another size would misplace every point.
    require_meta_size(o.depth.width, o.depth.height, depth_path);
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
