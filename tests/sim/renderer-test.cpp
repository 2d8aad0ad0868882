#include <gtest/gtest.h>

#include <cmath>

#include "sim/house-generator.h"
#include "sim/renderer.h"

namespace edgevln::sim {
namespace {

// A 10 m x 10 m room with 10 cm walls on its edges (inner faces at 0.05 and 9.95), and
// optionally a box and a cylinder.
House test_house(bool with_furniture) {
  House h;
  h.bounds = {0, 0, 10, 10};
  h.ceiling_height = 2.6;
  Room r;
  r.rect = h.bounds;
  r.wall_colour = {200, 100, 50};
  r.floor_colour = {100, 100, 100};
  h.rooms.push_back(r);
  const auto wall = [&](Rect b) {
    Solid s;
    s.box = b;
    s.y1 = h.ceiling_height;
    h.solids.push_back(s);
  };
  wall({-0.05, -0.05, 10.05, 0.05});
  wall({-0.05, 9.95, 10.05, 10.05});
  wall({-0.05, -0.05, 0.05, 10.05});
  wall({9.95, -0.05, 10.05, 10.05});
  if (with_furniture) {
    Solid box;  // 2 m tall box whose front face is at z = 2.5
    box.kind = SolidKind::Furniture;
    box.box = {4.5, 2.0, 5.5, 2.5};
    box.y1 = 2.0;
    box.colour = {0, 0, 255};
    h.solids.push_back(box);
    Solid low;  // a low table nearer the camera: the camera looks over it
    low.kind = SolidKind::Furniture;
    low.shape = Shape::Cylinder;
    low.centre = {5.0, 3.5};
    low.radius = 0.3;
    low.y1 = 0.5;
    low.colour = {0, 255, 0};
    h.solids.push_back(low);
  }
  return h;
}

AgentState at(double x, double z, double yaw) {
  AgentState s;
  s.position = {x, 0, z};
  s.yaw = yaw;
  return s;
}

TEST(Renderer, WallDepthIsZDepth) {
  const House h = test_house(false);
  const Renderer r(h);
  CameraConfig c;
  c.width = 64;
  c.height = 48;
  DepthImage d;
  r.render(at(5, 5, 0), c, nullptr, &d);
  // A fronto-parallel wall 4.95 m ahead has the same z-depth in every column.
  for (int u : {0, 10, 31, 32, 50, 63})
    EXPECT_NEAR(d.metres[static_cast<size_t>(24 * 64 + u)], 4.95, 1e-4) << "column " << u;
}

TEST(Renderer, FloorDepthBelowTheHorizon) {
  const House h = test_house(false);
  const Renderer r(h);
  CameraConfig c;
  c.width = 64;
  c.height = 48;
  DepthImage d;
  r.render(at(5, 5, 0), c, nullptr, &d);
  const Intrinsics k = camera_intrinsics(c);
  const int v = 47;  // bottom row: the ray drops 1.25 m at depth fy * 1.25 / (v + 0.5 - cy)
  EXPECT_NEAR(d.metres[static_cast<size_t>(v * 64 + 32)], 1.25 * k.fy / (v + 0.5 - k.cy), 1e-4);
}

TEST(Renderer, OcclusionOrder) {
  const House h = test_house(true);
  const Renderer r(h);
  CameraConfig c;
  c.width = 64;
  c.height = 48;
  Image rgb;
  DepthImage d;
  r.render(at(5, 9, 0), c, &rgb, &d);
  const size_t centre = static_cast<size_t>(24 * 64 + 32);
  // Camera at z = 9, height 1.25: the box front (z = 2.5) occludes the wall; the 0.5 m
  // table at z = 3.2-3.8 is below the horizon row and does not.
  EXPECT_NEAR(d.metres[centre], 6.5, 1e-4);
  EXPECT_GT(rgb.rgb[centre * 3 + 2], rgb.rgb[centre * 3 + 0]);  // blue box
  // A row just below the horizon looks over the table to the box's foot, but the bottom
  // row sees the table top or the floor in front of it, nearer than the box.
  EXPECT_LT(d.metres[static_cast<size_t>(47 * 64 + 32)], 6.5);
  // Above the box (2 m) the wall shows: a high row at the centre column is the wall.
  const Intrinsics k = camera_intrinsics(c);
  int v_high = -1;
  for (int v = 0; v < 24; ++v) {
    const double slope = -(v + 0.5 - k.cy) / k.fy;
    if (1.25 + slope * 6.5 > 2.02 && 1.25 + slope * 8.95 < 2.58) v_high = v;
  }
  ASSERT_GE(v_high, 0);
  EXPECT_NEAR(d.metres[static_cast<size_t>(v_high * 64 + 32)], 8.95, 1e-4);
  // The table, seen from 1.5 m in front of it, occludes the box's foot.
  r.render(at(5, 5.3, 0), c, &rgb, &d);
  int v_table = -1;
  for (int v = 25; v < 48; ++v) {
    const double slope = (v + 0.5 - k.cy) / k.fy;  // drop per metre
    if (1.25 - slope * 1.5 < 0.48 && 1.25 - slope * 2.1 > 0.02)
      v_table = v;  // meets the table's front/top
  }
  ASSERT_GE(v_table, 0);
  EXPECT_LT(d.metres[static_cast<size_t>(v_table * 64 + 32)], 2.1);
  EXPECT_GT(rgb.rgb[static_cast<size_t>(v_table * 64 + 32) * 3 + 1],
            rgb.rgb[static_cast<size_t>(v_table * 64 + 32) * 3 + 0]);
}

TEST(Renderer, BackProjectionLandsOnTheSurface) {
  // Intrinsics and pose consistency: a pixel's ray scaled by its depth, moved to the world
  // by camera_to_world, lands on the surface that pixel shows (floor y = 0, or a wall).
  const House h = test_house(false);
  const Renderer r(h);
  CameraConfig c;
  c.width = 80;
  c.height = 60;
  c.hfov_deg = 90;
  const AgentState s = at(3, 6, 0.5);
  const Observation obs = r.observe(s, c);
  const Intrinsics k = obs.intrinsics;
  const float* m = obs.camera_to_world.m;
  int checked_floor = 0, checked_wall = 0;
  for (int v = 0; v < 60; v += 7) {
    for (int u = 0; u < 80; u += 9) {
      const double z = obs.depth.metres[static_cast<size_t>(v * 80 + u)];
      const double X = (u + 0.5 - k.cx) / k.fx * z, Y = -(v + 0.5 - k.cy) / k.fy * z, Z = -z;
      const double wx = m[0] * X + m[1] * Y + m[2] * Z + m[3];
      const double wy = m[4] * X + m[5] * Y + m[6] * Z + m[7];
      const double wz = m[8] * X + m[9] * Y + m[10] * Z + m[11];
      const bool on_floor = std::abs(wy) < 1e-3;
      const bool on_ceiling = std::abs(wy - 2.6) < 1e-3;
      const bool on_wall = std::abs(wx - 0.05) < 1e-3 || std::abs(wx - 9.95) < 1e-3 ||
                           std::abs(wz - 0.05) < 1e-3 || std::abs(wz - 9.95) < 1e-3;
      EXPECT_TRUE(on_floor || on_ceiling || on_wall)
          << "pixel " << u << "," << v << " -> " << wx << "," << wy << "," << wz;
      checked_floor += on_floor;
      checked_wall += on_wall && !on_floor;
    }
  }
  EXPECT_GT(checked_floor, 5);
  EXPECT_GT(checked_wall, 5);
}

TEST(Renderer, DepthClippedAtMaxRange) {
  House h = test_house(false);
  const Renderer r(h);
  CameraConfig c;
  c.width = 32;
  c.height = 24;
  c.max_depth_m = 3.0;
  DepthImage d;
  r.render(at(5, 9, 0), c, nullptr, &d);  // the far wall is 8.95 m away
  EXPECT_FLOAT_EQ(d.metres[static_cast<size_t>(12 * 32 + 16)], 3.0f);
}

}  // namespace
}  // namespace edgevln::sim

namespace edgevln::sim {
namespace {

TEST(Renderer, NestedPartsTakeTheNearestHit) {
  // A low stand (0.6 m) with a screen on it set back from its front edge: a ray passing over
  // the stand's front edge meets the screen before it would come down onto the stand's top.
  House h = test_house(false);
  Solid stand;
  stand.kind = SolidKind::Furniture;
  stand.box = {4.0, 2.0, 6.0, 3.0};
  stand.y1 = 0.6;
  stand.colour = {200, 0, 0};
  h.solids.push_back(stand);
  Solid screen = stand;
  screen.box = {4.5, 2.4, 5.5, 2.5};
  screen.y0 = 0.6;
  screen.y1 = 1.2;
  screen.colour = {0, 0, 200};
  h.solids.push_back(screen);
  const Renderer r(h);
  CameraConfig c;
  c.width = 64;
  c.height = 48;
  DepthImage d;
  r.render(at(5, 5, 0), c, nullptr, &d);
  const Intrinsics k = camera_intrinsics(c);
  // Row whose ray is at height 0.65-1.2 at depth 2.5 (the screen's front face).
  int row = -1;
  for (int v = 24; v < 48; ++v) {
    const double drop = (v + 0.5 - k.cy) / k.fy;
    if (1.25 - drop * 2.5 > 0.65 && 1.25 - drop * 2.5 < 1.15) row = v;
  }
  ASSERT_GE(row, 0);
  EXPECT_NEAR(d.metres[static_cast<size_t>(row * 64 + 32)], 2.5, 1e-4);
}

}  // namespace
}  // namespace edgevln::sim

namespace edgevln::sim {
namespace {

TEST(Renderer, SurfaceLabelsNameWhatEachPixelShows) {
  House h = test_house(true);
  h.rooms[0].type = RoomType::Kitchen;
  h.rooms[0].wall_colour_name = "teal";
  Furniture sofa;  // the blue box of OcclusionOrder, named
  sofa.name = "sofa";
  sofa.colour_name = "blue";
  sofa.room = 0;
  h.furniture.push_back(sofa);
  h.solids[4].furniture = 0;
  const Renderer r(h);
  CameraConfig c;
  c.width = 64;
  c.height = 48;
  DepthImage d;
  SurfaceLabels labels;
  r.render(at(5, 9, 0), c, nullptr, &d, &labels);
  ASSERT_EQ(labels.width, 64);
  ASSERT_EQ(labels.surface.size(), 64u * 48u);
  const auto at_pixel = [&](int u, int v) { return static_cast<size_t>(v * 64 + u); };
  // The box ahead is the blue sofa of the kitchen.
  EXPECT_EQ(labels.surface[at_pixel(32, 24)], furniture_class("sofa"));
  EXPECT_EQ(surface_class_name(labels.surface[at_pixel(32, 24)]), "sofa");
  EXPECT_EQ(labels.colour[at_pixel(32, 24)], colour_class("blue"));
  EXPECT_EQ(labels.room[at_pixel(32, 24)], static_cast<uint8_t>(RoomType::Kitchen));
  // The outer columns see the teal walls beside it, the corners the floor and the ceiling;
  // the unnamed cylinder has no class. Every label agrees with the depth: a floor pixel lies
  // below the horizon, a ceiling pixel above it.
  EXPECT_EQ(labels.surface[at_pixel(0, 24)], kWall);
  EXPECT_EQ(labels.colour[at_pixel(0, 24)], colour_class("teal"));
  EXPECT_EQ(labels.surface[at_pixel(0, 47)], kFloor);
  EXPECT_EQ(labels.surface[at_pixel(0, 0)], kCeiling);
  EXPECT_EQ(labels.colour[at_pixel(0, 47)], kNoLabel);
  int walls = 0;
  for (int v = 0; v < 48; ++v)
    for (int u = 0; u < 64; ++u) {
      const uint8_t s = labels.surface[at_pixel(u, v)];
      if (s == kFloor) {
        EXPECT_GE(v, 24) << u << "," << v;
      }
      if (s == kCeiling) {
        EXPECT_LT(v, 24) << u << "," << v;
      }
      if (s == kWall) {
        EXPECT_NE(labels.colour[at_pixel(u, v)], kNoLabel);
      }
      walls += s == kWall;
      EXPECT_EQ(labels.room[at_pixel(u, v)], static_cast<uint8_t>(RoomType::Kitchen));
    }
  EXPECT_GT(walls, 64);
  // Rendering the labels changes nothing else.
  DepthImage alone;
  r.render(at(5, 9, 0), c, nullptr, &alone);
  EXPECT_EQ(alone.metres, d.metres);
}

TEST(Renderer, GeneratedHousesLabelEveryFurnitureKindTheyPlace) {
  EXPECT_EQ(furniture_class("no such thing"), kNoLabel);
  const House h = generate_house(3);
  for (const Furniture& f : h.furniture) {
    EXPECT_NE(furniture_class(f.name), kNoLabel) << f.name;
    EXPECT_EQ(surface_class_name(furniture_class(f.name)), f.name);
    EXPECT_NE(colour_class(f.colour_name), kNoLabel) << f.colour_name;
  }
  for (const Room& room : h.rooms) EXPECT_NE(colour_class(room.wall_colour_name), kNoLabel);
}

}  // namespace
}  // namespace edgevln::sim
