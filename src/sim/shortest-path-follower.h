// The expert: a greedy shortest-path follower on the grid, like Habitat's
// ShortestPathFollower. It aims at the farthest point of the geodesic path within a short
// look-ahead that is in line of sight, turns when that direction is more than a tolerance
// (half a turn by default) away from the heading, moves forward otherwise, and stops within
// `stop_radius` of the goal.
#pragma once

#include <string>

#include "sim/agent-motion.h"
#include "sim/geodesic.h"

namespace edgevln::sim {

struct FollowerConfig {
  double stop_radius = 0.5;  // metres of geodesic distance to the goal
  double lookahead = 1.0;    // metres along the grid path
  double turn_deg = 15.0;
  // Turns when the target is more than this many turns off the heading. Half a turn keeps the
  // heading closest to the target but zigzags (←↑→↑) along straight legs; one turn lets the
  // heading err by up to a turn and corrects less often.
  double tolerance_turns = 0.5;
  // Below half a turn the expert would turn back and forth; beyond three it strays from the
  // path more than the look-ahead corrects.
  static constexpr double kMinToleranceTurns = 0.5, kMaxToleranceTurns = 3.0;
};

// Throws Error "`what` is T, expected 0.5..3 turns ..." unless the tolerance is in range;
// `what` names where the value came from (an option, a field).
void check_tolerance_turns(double tolerance_turns, const std::string& what);

class ShortestPathFollower {
 public:
  // `to_goal` must be a field whose source is the goal and must outlive the follower. Throws
  // Error when the config's tolerance is out of range.
  explicit ShortestPathFollower(const DistanceField& to_goal, FollowerConfig config = {});
  Action next_action(const AgentState& state) const;

 private:
  const DistanceField& field_;
  FollowerConfig config_;
};

}  // namespace edgevln::sim
