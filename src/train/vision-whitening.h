// `edgevln whiten-vision`: fits the projector whitening (vision/projector-whitening.h) on the
// tokens of frames the simulator renders at random free poses in every house of an episodes
// file (the training houses), and writes the whitened vision GGUF.
#pragma once

#include <cstdint>
#include <string>

#include "sim/camera.h"
#include "train/reference-model.h"
#include "vision/projector-whitening.h"

namespace edgevln::train {

struct VisionWhiteningOptions {
  std::string vision_path, episodes_path, out_path;
  int poses_per_house = 64;
  uint64_t seed = 0;
  // Per coordinate, as the LLM's token embeddings at --llm-init-std 0.0625.
  double target_rms = 0.0625;
  sim::CameraConfig camera = reference_camera();
  int threads = 1;
  bool progress = true;
};

// Fits, writes out_path and returns the fit; throws Error naming the file or option at fault.
vision::ProjectorWhitening whiten_vision(const VisionWhiteningOptions& options);

}  // namespace edgevln::train
