// What a vision tower is trained to read from its pooled rows (the rows the LLM reads), from
// what the renderer knows for free: per token the share of its pixels of each surface class,
// room type, colour name and depth bin, each group with a last class "none" for pixels without
// that label; per frame the type of the room the camera stands in.
#pragma once

#include <edgevln/edgevln.h>

#include <string>
#include <vector>

#include "model/backbone-format.h"
#include "sim/surface-labels.h"

namespace edgevln::train {

struct LabelGroup {
  std::string name;  // surface | room | colour | depth | place
  std::vector<std::string> classes;
  bool per_frame = false;  // one row per frame (the mean of its tokens), else one per token
};

const std::vector<LabelGroup>& label_groups();
// Depth bin k holds depths in [edge k-1, edge k) (metres); the last bin everything beyond.
const std::vector<float>& depth_bin_edges();

// One frame's soft targets: per group (label_groups order) rows x classes floats, row-major by
// row, each row summing to 1. A pixel belongs to the patch its centre falls in after the
// squash-resize to image_size (pixels past the last whole patch to none), a token takes its
// patches' shares with the bilinear pooling weights.
std::vector<std::vector<float>> frame_targets(const sim::SurfaceLabels& labels,
                                              const DepthImage& depth, int standing_room_type,
                                              const model::VisionConfig& config);

}  // namespace edgevln::train
