#include "train/vision-labels.h"

#include <algorithm>

#include "sim/house-generator.h"
#include "sim/house.h"
#include "vision/pooling.h"

namespace edgevln::train {

const std::vector<float>& depth_bin_edges() {
  static const std::vector<float> edges = {0.5f, 1.0f, 1.5f, 2.0f, 3.0f, 4.0f, 6.0f};
  return edges;
}

namespace {

std::vector<LabelGroup> make_label_groups() {
  std::vector<std::string> surfaces, rooms, colours, depths;
  for (int s = 0; s < sim::surface_class_count(); ++s)
    surfaces.push_back(sim::surface_class_name(s));
  for (int r = 0; r < sim::kRoomTypeCount; ++r)
    rooms.push_back(sim::room_type_name(static_cast<sim::RoomType>(r)));
  colours = sim::colour_names();
  float from = 0;
  for (float edge : depth_bin_edges()) {
    depths.push_back(std::to_string(from).substr(0, 3) + "-" + std::to_string(edge).substr(0, 3) +
                     " m");
    from = edge;
  }
  depths.push_back(">" + std::to_string(from).substr(0, 3) + " m");
  std::vector<std::string> places = rooms;
  for (auto* group : {&surfaces, &rooms, &colours}) group->push_back("none");
  return {{"surface", surfaces, false},
          {"room", rooms, false},
          {"colour", colours, false},
          {"depth", depths, false},
          {"place", places, true}};
}

}  // namespace

const std::vector<LabelGroup>& label_groups() {
  static const std::vector<LabelGroup> groups = make_label_groups();
  return groups;
}

std::vector<std::vector<float>> frame_targets(const sim::SurfaceLabels& labels,
                                              const DepthImage& depth, int standing_room_type,
                                              const model::VisionConfig& config) {
  if (depth.width != labels.width || depth.height != labels.height)
    throw Error("vision labels: a " + std::to_string(depth.width) + "x" +
                std::to_string(depth.height) + " depth image for " + std::to_string(labels.width) +
                "x" + std::to_string(labels.height) + " labels");
  const std::vector<LabelGroup>& groups = label_groups();
  const int grid = static_cast<int>(config.patch_grid()), patches = grid * grid;
  const int pooled = static_cast<int>(config.pooled_grid), tokens = pooled * pooled;
  const double scale_x = static_cast<double>(config.image_size) / labels.width;
  const double scale_y = static_cast<double>(config.image_size) / labels.height;
  // Per patch, per pixel-labelled group (surface, room, colour, depth): class counts.
  std::vector<std::vector<float>> counts(4);
  for (int g = 0; g < 4; ++g)
    counts[static_cast<size_t>(g)].assign(
        static_cast<size_t>(patches) * groups[static_cast<size_t>(g)].classes.size(), 0.0f);
  std::vector<float> pixels(static_cast<size_t>(patches), 0.0f);
  const auto& edges = depth_bin_edges();
  for (int v = 0; v < labels.height; ++v) {
    const int row = static_cast<int>((v + 0.5) * scale_y) / static_cast<int>(config.patch_size);
    if (row >= grid) continue;
    for (int u = 0; u < labels.width; ++u) {
      const int col = static_cast<int>((u + 0.5) * scale_x) / static_cast<int>(config.patch_size);
      if (col >= grid) continue;
      const size_t patch = static_cast<size_t>(row * grid + col);
      const size_t px =
          static_cast<size_t>(v) * static_cast<size_t>(labels.width) + static_cast<size_t>(u);
      const float metres = depth.metres[px];
      const int bin =
          static_cast<int>(std::upper_bound(edges.begin(), edges.end(), metres) - edges.begin());
      const int classes[4] = {labels.surface[px], labels.room[px], labels.colour[px], bin};
      for (int g = 0; g < 4; ++g) {
        const int n = static_cast<int>(groups[static_cast<size_t>(g)].classes.size());
        const int c = classes[g] < n - (g < 3 ? 1 : 0) ? classes[g] : n - 1;  // else none
        counts[static_cast<size_t>(g)][patch * static_cast<size_t>(n) + static_cast<size_t>(c)] +=
            1.0f;
      }
      pixels[patch] += 1.0f;
    }
  }
  const std::vector<float> pooling = vision::bilinear_pooling_weights(grid, pooled);
  std::vector<std::vector<float>> targets(groups.size());
  for (int g = 0; g < 4; ++g) {
    const size_t n = groups[static_cast<size_t>(g)].classes.size();
    std::vector<float>& t = targets[static_cast<size_t>(g)];
    t.assign(static_cast<size_t>(tokens) * n, 0.0f);
    for (int q = 0; q < tokens; ++q) {
      float total = 0;
      for (int p = 0; p < patches; ++p) {
        const float w = pooling[static_cast<size_t>(q * patches + p)];
        if (w == 0 || pixels[static_cast<size_t>(p)] == 0) continue;
        for (size_t c = 0; c < n; ++c)
          t[static_cast<size_t>(q) * n + c] +=
              w * counts[static_cast<size_t>(g)][static_cast<size_t>(p) * n + c] /
              pixels[static_cast<size_t>(p)];
        total += w;
      }
      float* row = &t[static_cast<size_t>(q) * n];
      if (total > 0) {
        for (size_t c = 0; c < n; ++c) row[c] /= total;
      } else {
        row[n - 1] = 1.0f;  // a token over no whole patch: none (the depth group's far bin)
      }
    }
  }
  std::vector<float>& place = targets[4];
  place.assign(groups[4].classes.size(), 0.0f);
  if (standing_room_type < 0 || standing_room_type >= static_cast<int>(place.size()))
    throw Error("vision labels: the camera stands in no room (room type " +
                std::to_string(standing_room_type) + ")");
  place[static_cast<size_t>(standing_room_type)] = 1.0f;
  return targets;
}

}  // namespace edgevln::train
