#include <gtest/gtest.h>

#include <cmath>

#include "eval/metrics.h"

namespace edgevln::eval {
namespace {

TEST(Metrics, DtwHandComputed) {
  // Cost matrix |a_i - b_j|: a = 0,1,2 on x; b = 0,2. Best warp (0,0)->(1,0)->(2,1): 0 + 1 + 0.
  const std::vector<Point3> a = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}}, b = {{0, 0, 0}, {2, 0, 0}};
  EXPECT_NEAR(dtw_distance(a, b), 1.0, 1e-12);
  EXPECT_NEAR(ndtw(a, b), std::exp(-1.0 / (2 * 3.0)), 1e-12);
  // A 3-4-5 offset: every point of a 2-point path 5 m from a 1-point reference.
  EXPECT_NEAR(dtw_distance({{3, 0, 4}, {0, 0, 5}}, {{0, 0, 0}}), 10.0, 1e-12);
  // Repeated positions (collisions, turns) are dropped as VLN-CE does.
  const std::vector<Point3> dup = {{0, 0, 0}, {0, 0, 0}, {1, 0, 0}, {1, 0, 0}, {2, 0, 0}};
  EXPECT_NEAR(ndtw(dup, b), ndtw(a, b), 1e-12);
  EXPECT_NEAR(ndtw(b, b), 1.0, 1e-12);
}

TEST(Metrics, SplUsesEuclideanPathLength) {
  Trajectory t;
  // 0 -> 4 on x, then 3 on z: path length 7; final position (4, 0, 3), 2 m from goal.
  t.positions = {{0, 0, 0}, {2, 0, 0}, {4, 0, 0}, {4, 0, 3}};
  t.distances_to_goal = {6, 4.5, 3.5, 2.0};
  t.stop_called = true;
  t.steps = 4;
  const EpisodeMetrics m = compute_metrics(t, 5.0, {{0, 0, 0}, {4, 0, 3}});
  EXPECT_TRUE(m.success);
  EXPECT_TRUE(m.oracle_success);
  EXPECT_NEAR(m.tl, 7.0, 1e-12);
  EXPECT_NEAR(m.spl, 5.0 / 7.0, 1e-12);
  EXPECT_NEAR(m.ne, 2.0, 1e-12);
  EXPECT_EQ(m.steps, 4);
  // Shorter than the geodesic (it cannot be in a real run, but the formula caps at 1).
  const EpisodeMetrics m2 = compute_metrics(t, 10.0, {{0, 0, 0}});
  EXPECT_NEAR(m2.spl, 1.0, 1e-12);
}

TEST(Metrics, SuccessNeedsStopAndStrictThreshold) {
  Trajectory t;
  t.positions = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}};
  t.distances_to_goal = {5, 2.5, 4};
  t.stop_called = false;
  t.steps = 500;
  EpisodeMetrics m = compute_metrics(t, 5, {{0, 0, 0}});
  EXPECT_FALSE(m.success);
  EXPECT_TRUE(m.oracle_success);  // passed within 3 m, no STOP needed
  EXPECT_EQ(m.spl, 0.0);
  t.stop_called = true;
  t.distances_to_goal = {5, 4, 3.0};
  m = compute_metrics(t, 5, {{0, 0, 0}});
  EXPECT_FALSE(m.success);  // NE < 3.0, strictly
  EXPECT_FALSE(m.oracle_success);
}

}  // namespace
}  // namespace edgevln::eval
