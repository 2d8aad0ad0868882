// Free-space frames: the label follows the depth the frame was rendered with (the floor is not
// an obstacle, the nearer half is turned away from), and real houses give seeded later turns of
// the driver's format with both labels in them.
#include "train/free-space-frames.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "test-support.h"
#include "train/reference-model.h"
#include "train/train-fixtures.h"

using namespace edgevln;

namespace {

// Depth of an empty room's floor at the 160x120 reference camera, from the geometry: the ray
// through row v falls by (v + 0.5 - cy) / f per metre ahead and meets the floor `height_m` down.
// Above the horizon, `far_m` everywhere.
DepthImage empty_floor(const sim::CameraConfig& c, float far_m) {
  DepthImage d;
  d.width = c.width;
  d.height = c.height;
  d.metres.assign(static_cast<size_t>(c.width * c.height), far_m);
  const double f = (c.width / 2.0) / std::tan(c.hfov_deg * 3.14159265358979 / 360.0);
  for (int v = c.height / 2; v < c.height; ++v)
    for (int u = 0; u < c.width; ++u)
      d.metres[static_cast<size_t>(v * c.width + u)] =
          static_cast<float>(std::min<double>(far_m, c.height_m * f / (v + 0.5 - c.height / 2.0)));
  return d;
}

// A wall `at_m` ahead over the columns [u0, u1).
void wall(DepthImage& d, int u0, int u1, float at_m) {
  for (int v = 0; v < d.height; ++v)
    for (int u = u0; u < u1; ++u) d.metres[static_cast<size_t>(v * d.width + u)] = at_m;
}

}  // namespace

TEST(FreeSpaceFrames, TheLabelFollowsTheDepth) {
  const sim::CameraConfig c = train::reference_camera();
  DepthImage d = empty_floor(c, 10.0f);
  EXPECT_EQ(train::free_space_action(d, c, 2.5), Action::Forward) << "the floor is no obstacle";

  wall(d, c.width / 2, c.width, 1.0f);  // the right half is a wall at 1 m
  EXPECT_EQ(train::free_space_action(d, c, 2.5), Action::TurnLeft);
  EXPECT_EQ(train::free_space_action(d, c, 0.9), Action::Forward) << "nearer than the wall";

  d = empty_floor(c, 10.0f);
  wall(d, 0, c.width / 2 + 4, 2.0f);  // the left half and a little of the centre
  EXPECT_EQ(train::free_space_action(d, c, 2.5), Action::TurnRight);

  d = empty_floor(c, 10.0f);
  wall(d, 0, c.width / 4, 0.5f);  // outside the central third: not ahead
  EXPECT_EQ(train::free_space_action(d, c, 2.5), Action::Forward);

  d.metres.pop_back();  // not an image of the camera's size
  EXPECT_THROW(train::free_space_action(d, c, 2.5), Error);
  sim::CameraConfig other = c;
  other.width = 64;
  EXPECT_THROW(train::free_space_action(empty_floor(c, 10.0f), other, 2.5), Error);
}

TEST(FreeSpaceFrames, RealHousesGiveSeededLaterTurnsWithBothLabels) {
  const auto files = test::tiny_backbone();
  auto vision = VisionEncoder::load(files.vision_path);
  auto llm = LanguageModel::load(files.llm_path, LanguageModel::Options{});
  const train::WindowSequenceBuilder builder(*llm, train::reference_driver_options(),
                                             vision->tokens_per_frame());
  const auto episodes = test::generated_episodes("train", 2, 4).episodes;
  train::FreeSpaceOptions o;
  o.poses_per_episode = 12;
  o.seed = 7;
  const auto camera = train::reference_camera();
  const auto seqs = train::free_space_sequences(episodes, *vision, builder, camera, o, false);
  ASSERT_EQ(seqs.size(), 24u);

  const int32_t forward = builder.action_token(Action::Forward);
  const std::vector<int32_t> turns = {builder.action_token(Action::TurnLeft),
                                      builder.action_token(Action::TurnRight)};
  int forwards = 0;
  for (const auto& s : seqs) {
    ASSERT_EQ(s.labels.size(), 1u);
    EXPECT_EQ(s.label_positions, std::vector<int>{static_cast<int>(s.tokens.size()) - 1});
    EXPECT_EQ(std::count(s.tokens.begin(), s.tokens.end(), -1), vision->tokens_per_frame());
    EXPECT_EQ(s.image_rows.size(),
              static_cast<size_t>(vision->tokens_per_frame() * llm->embedding_dim()));
    const bool is_turn = std::find(turns.begin(), turns.end(), s.labels[0]) != turns.end();
    EXPECT_TRUE(s.labels[0] == forward || is_turn);
    forwards += s.labels[0] == forward;
  }
  EXPECT_GT(forwards, 0);
  EXPECT_LT(forwards, 24);

  const auto again = train::free_space_sequences(episodes, *vision, builder, camera, o, false);
  o.seed = 8;
  const auto other = train::free_space_sequences(episodes, *vision, builder, camera, o, false);
  for (size_t i = 0; i < seqs.size(); ++i) {
    EXPECT_EQ(seqs[i].image_rows, again[i].image_rows);
    EXPECT_EQ(seqs[i].labels, again[i].labels);
  }
  EXPECT_NE(seqs.front().image_rows, other.front().image_rows);

  o.poses_per_episode = 0;
  EXPECT_THROW(train::free_space_sequences(episodes, *vision, builder, camera, o, false), Error);
}
