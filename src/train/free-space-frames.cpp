#include "train/free-space-frames.h"

#include <algorithm>
#include <cstdio>

#include "sim/random-poses.h"
#include "sim/random.h"
#include "sim/scene.h"

namespace edgevln::train {

Action free_space_action(const DepthImage& depth, const sim::CameraConfig& camera,
                         double free_ahead_m) {
  const int w = depth.width, h = depth.height;
  // The floor's depth comes from the camera, so the image must be the camera's.
  if (w != camera.width || h != camera.height ||
      depth.metres.size() != static_cast<size_t>(w) * static_cast<size_t>(h))
    throw Error("free-space label: a depth image of " + std::to_string(w) + "x" +
                std::to_string(h) + " with " + std::to_string(depth.metres.size()) +
                " values, expected the camera's " + std::to_string(camera.width) + "x" +
                std::to_string(camera.height));
  const Intrinsics k = sim::camera_intrinsics(camera);
  // The floor's depth at row v (below the horizon): the camera height over the ray's slope.
  auto floor_depth = [&](int v) { return camera.height_m * k.fy / (v + 0.5 - k.cy); };
  double nearest_ahead = 1e9;
  double left = 0, right = 0;
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) {
      const float d =
          depth.metres[static_cast<size_t>(v) * static_cast<size_t>(w) + static_cast<size_t>(u)];
      if (v >= h / 2 && u >= w / 3 && u < w - w / 3 && d < floor_depth(v) - 0.05)
        nearest_ahead = std::min(nearest_ahead, double(d));
      (u < w / 2 ? left : right) += d;
    }
  if (nearest_ahead >= free_ahead_m) return Action::Forward;
  return left > right ? Action::TurnLeft : Action::TurnRight;
}

std::vector<TrainingSequence> free_space_sequences(const std::vector<eval::Episode>& episodes,
                                                   VisionEncoder& vision,
                                                   const WindowSequenceBuilder& builder,
                                                   const sim::CameraConfig& camera,
                                                   const FreeSpaceOptions& options, bool progress) {
  if (options.poses_per_episode < 1)
    throw Error("free-space frames: " + std::to_string(options.poses_per_episode) +
                " poses per episode, expected >= 1");
  if (!(options.free_ahead_m > 0))
    throw Error("free-space frames: a free distance of " + std::to_string(options.free_ahead_m) +
                " m, expected > 0");
  std::vector<TrainingSequence> out;
  for (size_t e = 0; e < episodes.size(); ++e) {
    const auto scene = sim::load_scene(episodes[e].scene_id);
    for (const sim::AgentState& state : sim::random_free_poses(*scene, options.poses_per_episode,
                                                               sim::derive_seed(options.seed, e))) {
      Image rgb;
      DepthImage depth;
      scene->renderer.render(state, camera, &rgb, &depth);
      std::vector<float> features;
      auto rows =
          vision.encode(rgb, nullptr, nullptr, builder.tower_features() ? &features : nullptr,
                        builder.features_layer());
      out.push_back(builder.frame_turn(
          std::move(rows), free_space_action(depth, camera, options.free_ahead_m),
          builder.tower_features() ? std::make_shared<const std::vector<float>>(std::move(features))
                                   : nullptr));
    }
    if (progress && ((e + 1) % 50 == 0 || e + 1 == episodes.size()))
      std::fprintf(stderr, "\rfree-space frames: %zu/%zu episodes", e + 1, episodes.size());
  }
  if (progress) std::fprintf(stderr, "\n");
  return out;
}

}  // namespace edgevln::train
