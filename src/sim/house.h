// A procedural house: rooms on a floor plan, doors, and the solids (walls, lintels,
// furniture) the renderer draws and the navigation grid avoids. All solids are vertical
// prisms (a box or a cylinder footprint between two heights), so one floor plan describes
// the house for rendering, collision and geodesics alike.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "sim/geometry.h"

namespace edgevln::sim {

enum class RoomType {
  Bedroom,
  Kitchen,
  LivingRoom,
  Bathroom,
  Hallway,
  Office,
  DiningRoom,
  LaundryRoom
};
inline constexpr int kRoomTypeCount = 8;
const char* room_type_name(RoomType type);  // "bedroom", "living room", ...

struct Rgb {
  uint8_t r = 0, g = 0, b = 0;
};

enum class WallPattern { Plain, Stripes, Wainscot, Tiles };
enum class FloorPattern { Wood, Tiles, Carpet, Stone };

struct Room {
  int id = 0;
  RoomType type = RoomType::Bedroom;
  Rect rect;  // between wall centre lines
  Rgb wall_colour;
  std::string wall_colour_name;
  WallPattern wall_pattern = WallPattern::Plain;
  Rgb floor_colour;
  FloorPattern floor_pattern = FloorPattern::Wood;
  double pattern_scale = 0.3;  // plank width / tile size in metres
};

struct Door {
  Vec2 a, b;  // ends of the opening, on a wall centre line
  int room_a = -1, room_b = -1;
  bool open_passage = false;  // no lintel: a wide opening between rooms
};

enum class SolidKind { Wall, Lintel, Furniture };
enum class Shape { Box, Cylinder };

struct Solid {
  SolidKind kind = SolidKind::Wall;
  Shape shape = Shape::Box;
  Rect box;           // footprint of a box
  Vec2 centre;        // cylinder axis
  double radius = 0;  // cylinder radius
  double y0 = 0, y1 = 0;
  Rgb colour;
  bool blocks_agent = true;
  int furniture = -1;  // index into House::furniture
  Rect bounds() const {
    return shape == Shape::Box
               ? box
               : Rect{centre.x - radius, centre.z - radius, centre.x + radius, centre.z + radius};
  }
};

struct Furniture {
  std::string name;         // "sofa"
  std::string colour_name;  // "blue"
  int room = -1;
  int solid = -1;  // index into House::solids
  Vec2 centre;
  double height = 0;
};

struct House {
  int number = 0;  // scene number: edgevln/house_NNNN
  uint64_t seed = 0;
  Rect bounds;  // outer footprint (wall centre lines)
  double ceiling_height = 2.7;
  std::vector<Room> rooms;
  std::vector<Door> doors;
  std::vector<Solid> solids;
  std::vector<Furniture> furniture;

  // Index of the room whose rectangle holds p (the first one on a shared wall); -1 outside.
  int room_at(Vec2 p) const;
  std::string room_name(int room) const;  // "the kitchen"-free name: "kitchen"
};

}  // namespace edgevln::sim
