#include "train/labelled-frames.h"

#include <edgevln/edgevln.h>

#include <set>

#include "eval/episode-io.h"
#include "sim/random-poses.h"
#include "sim/random.h"
#include "sim/renderer.h"
#include "train/vision-graph.h"
#include "train/vision-labels.h"
#include "vision/preprocess.h"

namespace edgevln::train {

LabelledFrame render_labelled_frame(const sim::Scene& scene, const sim::AgentState& pose,
                                    const sim::CameraConfig& camera,
                                    const model::VisionConfig& config) {
  Image rgb;
  DepthImage depth;
  sim::SurfaceLabels labels;
  scene.renderer.render(pose, camera, &rgb, &depth, &labels);
  const int room = scene.house.room_at(sim::floor_point(pose.position));
  if (room < 0)
    throw Error(scene.scene_id + ": a pose outside every room, at (" +
                std::to_string(pose.position[0]) + ", " + std::to_string(pose.position[2]) + ")");
  LabelledFrame frame;
  frame.patches = cut_patches(vision::preprocess_image(rgb, static_cast<int>(config.image_size),
                                                       config.image_mean, config.image_std),
                              config);
  frame.targets = frame_targets(
      labels, depth, static_cast<int>(scene.house.rooms[static_cast<size_t>(room)].type), config);
  return frame;
}

std::vector<std::shared_ptr<const sim::Scene>> episode_scenes(const std::string& episodes_path) {
  std::set<std::string> ids;
  for (const auto& e : eval::read_episodes(episodes_path).episodes) ids.insert(e.scene_id);
  if (ids.empty()) throw Error(episodes_path + ": no episodes");
  std::vector<std::shared_ptr<const sim::Scene>> scenes;
  for (const std::string& id : ids) scenes.push_back(sim::load_scene(id));
  return scenes;
}

LabelledFrame stream_frame(const std::vector<std::shared_ptr<const sim::Scene>>& scenes,
                           uint64_t seed, int64_t step, int index, const sim::CameraConfig& camera,
                           const model::VisionConfig& config) {
  const uint64_t frame_seed = sim::derive_seed(sim::derive_seed(seed, static_cast<uint64_t>(step)),
                                               static_cast<uint64_t>(index));
  const sim::Scene& scene = *scenes[frame_seed % scenes.size()];
  // A free cell's centre on a shared wall line may fall in no room's rectangle: draw again.
  for (uint64_t attempt = 0;; ++attempt) {
    const sim::AgentState pose =
        sim::random_free_poses(scene, 1, sim::derive_seed(frame_seed, attempt))[0];
    if (scene.house.room_at(sim::floor_point(pose.position)) >= 0 || attempt == 15)
      return render_labelled_frame(scene, pose, camera, config);
  }
}

}  // namespace edgevln::train
