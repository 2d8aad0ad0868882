#include <gtest/gtest.h>

#include <cmath>

#include "sim/agent-motion.h"
#include "sim/camera.h"

namespace edgevln::sim {
namespace {

NavGrid room_grid() {
  // 4 m x 4 m, 5 cm cells, free for z > 1.0 (a wall along x at z = 1.0).
  const int n = 80;
  std::vector<uint8_t> free(static_cast<size_t>(n * n), 0);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) free[static_cast<size_t>(j * n + i)] = (j * 0.05 >= 1.0) ? 1 : 0;
  return NavGrid(n, n, 0.05, {0, 0}, free);
}

TEST(AgentMotion, ForwardMovesQuarterMetreAlongHeading) {
  const NavGrid g = room_grid();
  AgentState s;
  s.position = {2.0, 0, 3.0};
  s.yaw = 0;  // faces -z
  const StepOutcome o = apply_action(g, &s, Action::Forward);
  EXPECT_FALSE(o.collided);
  EXPECT_NEAR(s.position[0], 2.0, 1e-9);
  EXPECT_NEAR(s.position[2], 2.75, 1e-9);
  s.yaw = kPi / 2;  // faces -x after a quarter turn left
  apply_action(g, &s, Action::Forward);
  EXPECT_NEAR(s.position[0], 1.75, 1e-9);
}

TEST(AgentMotion, TurnsAreFifteenDegrees) {
  const NavGrid g = room_grid();
  AgentState s;
  s.position = {2, 0, 3};
  apply_action(g, &s, Action::TurnLeft);
  EXPECT_NEAR(s.yaw, 15 * kPi / 180, 1e-12);
  for (int k = 0; k < 25; ++k) apply_action(g, &s, Action::TurnRight);
  EXPECT_NEAR(wrap_angle(s.yaw), 0, 1e-9);  // 1 left, 25 right: net -360 degrees
}

TEST(AgentMotion, SlidesAlongAWall) {
  const NavGrid g = room_grid();
  AgentState s;
  s.position = {2.0, 0, 1.06};  // just off the wall
  s.yaw = kPi / 4;              // 45 degrees left of -z: towards -x and -z
  const StepOutcome o = apply_action(g, &s, Action::Forward);
  EXPECT_TRUE(o.collided);
  // z is blocked after a few centimetres; x keeps moving (about 0.25 * sin 45 = 0.177 m).
  EXPECT_GE(s.position[2], 1.0);
  EXPECT_NEAR(s.position[0], 2.0 - 0.25 * std::sin(kPi / 4), 0.02);
}

TEST(AgentMotion, HeadOnIntoAWallStops) {
  const NavGrid g = room_grid();
  AgentState s;
  s.position = {2.0, 0, 1.1};
  s.yaw = 0;
  const StepOutcome o = apply_action(g, &s, Action::Forward);
  EXPECT_TRUE(o.collided);
  EXPECT_GE(s.position[2], 1.0);
  EXPECT_NEAR(s.position[0], 2.0, 1e-9);
}

TEST(Camera, PoseAndIntrinsics) {
  CameraConfig c;
  const Intrinsics k = camera_intrinsics(c);
  EXPECT_NEAR(k.fx, 320.0 / std::tan(79.0 * kPi / 360.0), 1e-3);
  EXPECT_FLOAT_EQ(k.fy, k.fx);
  EXPECT_FLOAT_EQ(k.cx, 320);
  EXPECT_FLOAT_EQ(k.cy, 240);
  AgentState s;
  s.position = {1, 0, 2};
  s.yaw = kPi / 2;
  const Pose p = camera_pose(s, c);
  // The camera's -z axis (third column, negated) is the heading: -x at yaw 90 degrees.
  EXPECT_NEAR(-p.m[2], -1.0, 1e-6);
  EXPECT_NEAR(-p.m[10], 0.0, 1e-6);
  EXPECT_NEAR(p.m[7], 1.25, 1e-6);
  EXPECT_NEAR(p.m[3], 1.0, 1e-6);
  EXPECT_NEAR(quaternion_to_yaw(yaw_to_quaternion(0.7)), 0.7, 1e-12);
}

}  // namespace
}  // namespace edgevln::sim
