// VLN-CE's episode metrics (its habitat_extensions/measures.py, habitat-lab v0.2.4;
// docs/evaluation.md), computed from one trajectory:
//   NE      geodesic distance from the final position to the goal
//   success STOP called and NE < 3.0 m
//   OSR     the geodesic distance was < 3.0 m at some position (start included), STOP not needed
//   TL      Euclidean path length: sum of |p[k+1] - p[k]| over the positions
//   SPL     success * D0 / max(D0, TL), D0 = the episode's info.geodesic_distance
//   nDTW    exp(-DTW(agent, gt) / (|gt| * 3.0)), Euclidean point distance, *exact* DTW over
//           the agent's positions with consecutive duplicates removed (VLN-CE uses fastdtw)
//   steps   actions taken, STOP included
#pragma once

#include <vector>

#include "eval/episode.h"

namespace edgevln::eval {

struct Trajectory {
  std::vector<Point3> positions;          // start, then the position after every action
  std::vector<double> distances_to_goal;  // geodesic, one per position
  bool stop_called = false;
  int steps = 0;
};

struct EpisodeMetrics {
  bool success = false;
  bool oracle_success = false;
  double spl = 0;
  double ne = 0;
  double tl = 0;
  double ndtw = 0;
  int steps = 0;
};

// Exact dynamic-time-warping distance with Euclidean point cost.
double dtw_distance(const std::vector<Point3>& a, const std::vector<Point3>& b);
double ndtw(const std::vector<Point3>& agent, const std::vector<Point3>& gt,
            double success_distance = 3.0);
double path_length(const std::vector<Point3>& positions);
EpisodeMetrics compute_metrics(const Trajectory& trajectory, double start_geodesic,
                               const std::vector<Point3>& gt_locations,
                               double success_distance = 3.0);

}  // namespace edgevln::eval
