// Frames of the embedded simulator with the labels a vision tower is trained on: rendered at
// random free poses, cut into the patch columns of the training graph, with their soft targets.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "model/backbone-format.h"
#include "sim/camera.h"
#include "sim/scene.h"

namespace edgevln::train {

struct LabelledFrame {
  std::vector<float> patches;               // cut_patches of the preprocessed frame
  std::vector<std::vector<float>> targets;  // frame_targets
};

LabelledFrame render_labelled_frame(const sim::Scene& scene, const sim::AgentState& pose,
                                    const sim::CameraConfig& camera,
                                    const model::VisionConfig& config);

// The scenes of an episodes file, loaded once, in scene-id order; throws naming the file when it
// has none.
std::vector<std::shared_ptr<const sim::Scene>> episode_scenes(const std::string& episodes_path);

// The (seed, step, index) frame of a stream over `scenes`: a scene and a free pose in it, both
// drawn from a seed derived from the three.
LabelledFrame stream_frame(const std::vector<std::shared_ptr<const sim::Scene>>& scenes,
                           uint64_t seed, int64_t step, int index, const sim::CameraConfig& camera,
                           const model::VisionConfig& config);

}  // namespace edgevln::train
