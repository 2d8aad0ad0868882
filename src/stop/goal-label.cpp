#include "stop/goal-label.h"

#include <algorithm>
#include <cmath>

namespace edgevln::stop {

bool goal_in_sight(const Observation& obs, const std::array<double, 3>& goal, double max_depth_m,
                   double reach_m) {
  if (!obs.has_pose || !obs.has_depth) return false;
  const float* m = obs.camera_to_world.m;
  const double tx = m[3], tz = m[11];
  // The goal at camera height, in the camera frame: R^T (p - t); R's columns are the axes.
  const double dx = goal[0] - tx, dy = 0.0, dz = goal[2] - tz;
  if (std::hypot(dx, dz) < reach_m) return true;
  const double x = m[0] * dx + m[4] * dy + m[8] * dz;
  const double z = m[2] * dx + m[6] * dy + m[10] * dz;
  const double depth = -z;  // z-depth: the camera looks along -z
  if (depth <= 0 || depth > max_depth_m) return false;
  const Intrinsics& k = obs.intrinsics;
  const double column = k.cx + k.fx * x / depth;
  const int w = obs.depth.width, h = obs.depth.height;
  if (!(column >= 0 && column < w) || h <= 0) return false;
  // The horizontal ray at camera height meets the image at row centre cy - 0.5, between two
  // rows for an even height: the farther of them is the one that does not cut the ray short.
  const int u = static_cast<int>(column);
  const int lower = std::clamp(static_cast<int>(std::floor(k.cy - 0.5)), 0, h - 1);
  const int upper = std::clamp(static_cast<int>(std::ceil(k.cy - 0.5)), 0, h - 1);
  float seen = 0;
  bool valid = false;
  for (int v : {lower, upper}) {
    const float d =
        obs.depth.metres[static_cast<size_t>(v) * static_cast<size_t>(w) + static_cast<size_t>(u)];
    if (std::isfinite(d) && d > 0) {
      seen = std::max(seen, d);
      valid = true;
    }
  }
  // No reading along the ray: nothing was measured to hide the goal.
  return !valid || depth <= static_cast<double>(seen) + 0.05;
}

int closest_approach_step(const std::vector<double>& distances) {
  if (distances.empty()) return 0;
  return static_cast<int>(std::min_element(distances.begin(), distances.end()) - distances.begin());
}

float goal_rank(double distance, bool visible, int step, int closest_step) {
  if (!visible || step > closest_step) return 0.0f;
  return static_cast<float>(std::clamp(1.0 - distance / kRankDistance, 0.0, 1.0));
}

}  // namespace edgevln::stop
