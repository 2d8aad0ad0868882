// What a stop head learns to predict (the paper's goal_rank_camera_height): per decision,
// clip(1 - d / 5 m, 0, 1) of the geodesic distance d to the goal, set to 0 after the step of
// closest approach and whenever the goal point at camera height is out of the camera's sight.
#pragma once

#include <edgevln/edgevln.h>

#include <array>
#include <vector>

namespace edgevln::stop {

inline constexpr double kRankDistance = 5.0;  // d_max, metres

// The camera-height visibility test: the goal's floor point lifted to the camera's height
// falls inside the image (horizontal field of view, in front of the camera) and nearer than
// the depth the camera measured along that ray (so no wall or furniture hides it), within the
// depth range. A goal closer than `reach` on the floor plan counts as visible: the agent is
// standing on it. Needs the observation's pose, intrinsics and depth.
bool goal_in_sight(const Observation& observation, const std::array<double, 3>& goal,
                   double max_depth_m = 10.0, double reach_m = 0.25);

// The first position of smallest geodesic distance: the step of closest approach.
int closest_approach_step(const std::vector<double>& distances);

// The target of one decision at `step`.
float goal_rank(double distance, bool visible, int step, int closest_step);

}  // namespace edgevln::stop
