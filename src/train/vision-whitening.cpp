#include "train/vision-whitening.h"

#include <edgevln/edgevln.h>

#include <cstdio>
#include <set>

#include "eval/episode-io.h"
#include "sim/random-poses.h"
#include "sim/random.h"
#include "sim/scene.h"

namespace edgevln::train {

vision::ProjectorWhitening whiten_vision(const VisionWhiteningOptions& o) {
  if (o.vision_path.empty() || o.episodes_path.empty() || o.out_path.empty())
    throw Error("whiten-vision: --vision, --episodes and --out are required");
  if (o.poses_per_house < 1) throw Error("whiten-vision: --poses-per-house must be >= 1");
  if (o.out_path == o.vision_path) throw Error("whiten-vision: --out must differ from --vision");
  std::set<std::string> scenes;
  for (const auto& e : eval::read_episodes(o.episodes_path).episodes) scenes.insert(e.scene_id);
  if (scenes.empty()) throw Error(o.episodes_path + ": no episodes");

  RuntimeOptions runtime;
  runtime.threads = o.threads;
  auto vision = VisionEncoder::load(o.vision_path, runtime);
  std::vector<float> rows;
  size_t done = 0;
  for (const std::string& id : scenes) {
    const auto scene = sim::load_scene(id);
    for (const auto& pose :
         sim::random_free_poses(*scene, o.poses_per_house, sim::derive_seed(o.seed, done))) {
      Image rgb;
      scene->renderer.render(pose, o.camera, &rgb, nullptr);
      const auto tokens = vision->encode(rgb);
      rows.insert(rows.end(), tokens.begin(), tokens.end());
    }
    ++done;
    if (o.progress) std::fprintf(stderr, "\rwhiten-vision: %zu/%zu houses", done, scenes.size());
  }
  if (o.progress) std::fprintf(stderr, "\n");
  const vision::ProjectorWhitening w =
      vision::fit_projector_whitening(rows, vision->embedding_dim(), o.target_rms);
  char description[256];
  std::snprintf(description, sizeof description,
                "ZCA on %zu token rows of %d poses in each of %zu houses of %s (seed %llu, %dx%d): "
                "%d directions kept, spread %.6g",
                rows.size() / static_cast<size_t>(vision->embedding_dim()), o.poses_per_house,
                scenes.size(), o.episodes_path.c_str(), static_cast<unsigned long long>(o.seed),
                o.camera.width, o.camera.height, w.directions, w.scale);
  vision::write_whitened_vision(o.vision_path, w, o.out_path, description);
  return w;
}

}  // namespace edgevln::train
