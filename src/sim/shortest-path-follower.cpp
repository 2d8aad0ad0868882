#include "sim/shortest-path-follower.h"

#include <cmath>
#include <cstdio>

namespace edgevln::sim {

void check_tolerance_turns(double tolerance_turns, const std::string& what) {
  if (tolerance_turns >= FollowerConfig::kMinToleranceTurns &&
      tolerance_turns <= FollowerConfig::kMaxToleranceTurns)
    return;
  char text[160];
  std::snprintf(text, sizeof text,
                " is %g, expected %g..%g turns (below half a turn the expert turns back and forth)",
                tolerance_turns, FollowerConfig::kMinToleranceTurns,
                FollowerConfig::kMaxToleranceTurns);
  throw Error(what + text);
}

ShortestPathFollower::ShortestPathFollower(const DistanceField& to_goal, FollowerConfig config)
    : field_(to_goal), config_(config) {
  check_tolerance_turns(config_.tolerance_turns, "FollowerConfig::tolerance_turns");
}

Action ShortestPathFollower::next_action(const AgentState& state) const {
  const Vec2 p = floor_point(state.position);
  const double d = field_.distance(p);
  if (d == DistanceField::kUnreachable || d < config_.stop_radius) return Action::Stop;
  Vec2 target = field_.source();
  if (!field_.grid().line_of_sight(p, target)) {
    const std::vector<Vec2> path = field_.path_from(p);
    double along = 0;
    target = path.empty() ? target : path.front();
    for (size_t k = 1; k < path.size(); ++k) {
      along += distance(path[k], path[k - 1]);
      if (along > config_.lookahead) break;
      if (field_.grid().line_of_sight(p, path[k])) target = path[k];
    }
  }
  const Vec2 dir = target - p;
  if (length(dir) < 1e-6) return Action::Stop;
  const double delta = wrap_angle(yaw_of_direction(dir) - state.yaw);
  const double tolerance = config_.tolerance_turns * config_.turn_deg * kPi / 180.0 + 1e-6;
  if (delta > tolerance) return Action::TurnLeft;
  if (delta < -tolerance) return Action::TurnRight;
  return Action::Forward;
}

}  // namespace edgevln::sim
