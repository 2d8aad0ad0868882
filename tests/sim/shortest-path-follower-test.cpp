#include <gtest/gtest.h>

#include <string>

#include "sim/shortest-path-follower.h"

namespace edgevln::sim {
namespace {

// An open 4 m square with the goal 3 m straight ahead of an agent at yaw 0 (facing -z).
struct OpenRoom {
  NavGrid grid{80, 80, 0.05, {0, 0}, std::vector<uint8_t>(80 * 80, 1)};
  DistanceField to_goal{grid, {2.0, 0.5}};
  AgentState agent_facing(double yaw_deg) const {
    AgentState s;
    s.position = {2.0, 0.0, 3.5};
    s.yaw = yaw_deg * kPi / 180.0;
    return s;
  }
};

TEST(ShortestPathFollower, TurnsTowardsATargetBeyondItsTolerance) {
  const OpenRoom room;
  const ShortestPathFollower half_turn(room.to_goal);
  EXPECT_EQ(half_turn.next_action(room.agent_facing(0)), Action::Forward);
  EXPECT_EQ(half_turn.next_action(room.agent_facing(5)), Action::Forward);
  // 10 degrees to the left of the target is more than half a turn (7.5): turn right, back.
  EXPECT_EQ(half_turn.next_action(room.agent_facing(10)), Action::TurnRight);
  EXPECT_EQ(half_turn.next_action(room.agent_facing(-10)), Action::TurnLeft);

  FollowerConfig one_turn;
  one_turn.tolerance_turns = 1.0;
  const ShortestPathFollower straighter(room.to_goal, one_turn);
  EXPECT_EQ(straighter.next_action(room.agent_facing(10)), Action::Forward);
  EXPECT_EQ(straighter.next_action(room.agent_facing(-10)), Action::Forward);
  EXPECT_EQ(straighter.next_action(room.agent_facing(20)), Action::TurnRight);
}

TEST(ShortestPathFollower, RejectsAToleranceOutOfRange) {
  const OpenRoom room;
  for (const double turns : {0.25, 3.5, -1.0}) {
    FollowerConfig config;
    config.tolerance_turns = turns;
    try {
      const ShortestPathFollower follower(room.to_goal, config);
      ADD_FAILURE() << "accepted " << turns << " turns";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("tolerance_turns"), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(check_tolerance_turns(0.49, "--expert-tolerance"), Error);
  EXPECT_NO_THROW(check_tolerance_turns(0.5, "--expert-tolerance"));
  EXPECT_NO_THROW(check_tolerance_turns(3.0, "--expert-tolerance"));
}

}  // namespace
}  // namespace edgevln::sim
