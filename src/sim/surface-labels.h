// What the renderer knows about every pixel it draws, as labels for training a vision tower:
// the kind of surface (floor, ceiling, wall, door frame, each furniture type), the type of the
// room that surface belongs to, and the palette name of its colour (furniture and walls).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace edgevln::sim {

inline constexpr uint8_t kNoLabel = 255;  // furniture without a name, the void, a floor colour

// Surface classes: these four, then one per furniture_names() entry.
enum SurfaceClass : uint8_t { kFloor = 0, kCeiling = 1, kWall = 2, kDoorFrame = 3 };
inline constexpr int kFirstFurnitureClass = 4;

int surface_class_count();
std::string surface_class_name(int surface);       // "floor", ..., "sofa"
uint8_t furniture_class(const std::string& name);  // kNoLabel for a name the generator never uses
int colour_class_count();                          // colour_names()
uint8_t colour_class(const std::string& name);     // kNoLabel for an unknown name
// Room labels are RoomType values (kRoomTypeCount of them).

// Row-major per pixel, the size of the image rendered with them.
struct SurfaceLabels {
  int width = 0, height = 0;
  std::vector<uint8_t> surface, room, colour;
};

}  // namespace edgevln::sim
