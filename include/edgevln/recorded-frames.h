// EdgeVLN's frame-directory reader: the recorded observations `edgevln record` writes and
// `edgevln run` and `edgevln bench` replay, for programs that drive a Driver over them.
#pragma once

#include <edgevln/edgevln.h>

#include <cstddef>
#include <memory>
#include <string>

namespace edgevln {

// A recorded frame directory (docs/simulator.md, "Frame directory format": meta.json,
// poses.jsonl, frames/NNNNNN.png, depth/NNNNNN.png) read back into the observations that were
// recorded, byte for byte, as `edgevln run` replays them.
class RecordedFrames {
 public:
  // Reads meta.json and poses.jsonl; the images are read by load().
  static std::unique_ptr<RecordedFrames> open(const std::string& dir);
  virtual ~RecordedFrames() = default;

  virtual size_t size() const = 0;                     // frames
  virtual const std::string& instruction() const = 0;  // meta.json's; empty without one
  // Frame `index` (0-based): RGB, and depth, pose and intrinsics where they were recorded.
  virtual Observation load(size_t index) const = 0;
};

}  // namespace edgevln
