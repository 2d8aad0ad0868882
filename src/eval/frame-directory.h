// Reading a recorded frame directory (docs/simulator.md, "Frame directory format") back into
// observations, byte for byte what was recorded: the replay input of `edgevln run` and bench.
#pragma once

#include <edgevln/edgevln.h>

#include <string>
#include <vector>

namespace edgevln::eval {

class FrameDirectory {
 public:
  explicit FrameDirectory(const std::string& dir);  // reads meta.json and poses.jsonl

  size_t size() const { return frames_.size(); }
  const std::string& instruction() const { return instruction_; }
  const std::string& path() const { return dir_; }
  double timestamp(size_t index) const { return frames_.at(index).timestamp_s; }
  // RGB, and depth/pose/intrinsics where the directory has them.
  Observation load(size_t index) const;

 private:
  void require_meta_size(int width, int height, const std::string& path) const;

  struct Frame {
    double timestamp_s = 0;
    bool has_pose = false;
    Pose pose;
    Intrinsics intrinsics;
  };
  std::string dir_;
  std::string instruction_;
  int width_ = 0, height_ = 0;  // meta.json's image size; 0 where it states none
  bool has_depth_ = false;      // depth/ holds a file per frame
  std::vector<Frame> frames_;
};

}  // namespace edgevln::eval
