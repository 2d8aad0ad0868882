#include <gtest/gtest.h>

#include <set>

#include "sim/environment.h"
#include "sim/house-generator.h"
#include "sim/scene.h"

namespace edgevln::sim {
namespace {

TEST(HouseGenerator, DeterministicPerNumber) {
  const House a = generate_house(7), b = generate_house(7), c = generate_house(8);
  ASSERT_EQ(a.solids.size(), b.solids.size());
  for (size_t k = 0; k < a.solids.size(); ++k) {
    EXPECT_EQ(a.solids[k].box.x0, b.solids[k].box.x0);
    EXPECT_EQ(a.solids[k].centre.z, b.solids[k].centre.z);
  }
  EXPECT_TRUE(a.bounds.width() != c.bounds.width() || a.solids.size() != c.solids.size());
}

TEST(HouseGenerator, RoomsAreConnectedAndFurnished) {
  for (int n : {0, 1000, 2000}) {
    const House h = generate_house(n);
    EXPECT_GE(h.rooms.size(), 6u);
    EXPECT_GE(h.bounds.width(), 14.0);
    std::set<RoomType> types;
    for (const Room& r : h.rooms) types.insert(r.type);
    EXPECT_TRUE(types.count(RoomType::Hallway));
    EXPECT_TRUE(types.count(RoomType::Kitchen));
    EXPECT_TRUE(types.count(RoomType::LivingRoom));
    EXPECT_GE(h.furniture.size(), h.rooms.size());
    const NavGrid g = NavGrid::from_house(h);
    int count = 0;
    const std::vector<int> label = g.components(&count);
    int first = -2;
    for (const Door& d : h.doors) {
      const Cell c = g.cell_of((d.a + d.b) * 0.5);
      ASSERT_TRUE(g.is_free(c.i, c.j)) << "house " << n;
      if (first == -2) first = label[g.index(c.i, c.j)];
      EXPECT_EQ(label[g.index(c.i, c.j)], first) << "house " << n;
    }
    // Every room has free cells in the doors' component.
    for (const Room& r : h.rooms) {
      bool reachable = false;
      for (int j = 0; j < g.height() && !reachable; ++j)
        for (int i = 0; i < g.width() && !reachable; ++i)
          if (g.is_free(i, j) && label[g.index(i, j)] == first &&
              r.rect.grown(-0.1).contains(g.centre_of(i, j)))
            reachable = true;
      EXPECT_TRUE(reachable) << "house " << n << " room " << r.id;
    }
  }
}

TEST(Scene, RefusesForeignSceneIds) {
  try {
    load_scene("mp3d/zsNo4HB9uLZ/zsNo4HB9uLZ.glb");
    FAIL() << "expected an Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("zsNo4HB9uLZ"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("Habitat"), std::string::npos);
  }
  int n = 0;
  EXPECT_TRUE(parse_house_scene_id("edgevln/house_0042", &n));
  EXPECT_EQ(n, 42);
}

}  // namespace
}  // namespace edgevln::sim
