#include "sim/house-generator.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "sim/nav-grid.h"
#include "sim/random.h"

namespace edgevln::sim {
namespace {

constexpr double kWallThickness = 0.1;
constexpr double kDoorHeight = 2.1;

struct NamedColour {
  const char* name;
  Rgb rgb;
};

const std::vector<NamedColour>& wall_palette() {
  static const std::vector<NamedColour> p = {
      {"cream", {236, 226, 198}},      {"light blue", {172, 198, 222}},
      {"sage green", {172, 196, 160}}, {"pale yellow", {238, 222, 150}},
      {"salmon", {226, 160, 140}},     {"lavender", {192, 178, 216}},
      {"grey", {190, 190, 190}},       {"peach", {242, 196, 158}},
      {"mint", {170, 222, 200}},       {"white", {238, 238, 232}},
      {"teal", {110, 168, 168}},       {"terracotta", {196, 116, 86}}};
  return p;
}

const std::vector<NamedColour>& object_palette() {
  static const std::vector<NamedColour> p = {
      {"red", {180, 40, 36}},     {"blue", {40, 70, 170}},    {"green", {46, 128, 60}},
      {"yellow", {222, 190, 40}}, {"white", {235, 235, 230}}, {"black", {35, 35, 38}},
      {"brown", {112, 72, 40}},   {"grey", {128, 128, 132}},  {"orange", {222, 120, 30}},
      {"purple", {110, 54, 140}}, {"beige", {210, 190, 150}}, {"pink", {220, 130, 160}},
      {"wooden", {150, 104, 60}}, {"silver", {175, 178, 185}}};
  return p;
}

NamedColour colour(const std::string& name) {
  for (const auto& c : object_palette())
    if (name == c.name) return c;
  return object_palette()[0];
}

enum class Placement { Wall, Centre };

struct Item {
  const char* name;
  double w, d, h;  // along the wall, away from the wall, height
  Shape shape;
  Placement placement;
  std::vector<std::string> colours;
  bool required;
};

std::vector<Item> catalogue(RoomType type) {
  using S = Shape;
  using P = Placement;
  switch (type) {
    case RoomType::Bedroom:
      return {
          {"bed", 1.6, 2.0, 0.55, S::Box, P::Wall, {"white", "blue", "grey", "beige", "red"}, true},
          {"wardrobe", 1.2, 0.6, 2.0, S::Box, P::Wall, {"wooden", "white", "brown"}, false},
          {"nightstand", 0.5, 0.4, 0.55, S::Box, P::Wall, {"wooden", "white"}, false},
          {"dresser", 1.2, 0.5, 0.9, S::Box, P::Wall, {"wooden", "white", "brown"}, false},
          {"plant", 0.5, 0.5, 1.1, S::Cylinder, P::Wall, {"green"}, false}};
    case RoomType::Kitchen:
      return {
          {"fridge", 0.75, 0.7, 1.8, S::Box, P::Wall, {"white", "silver", "black"}, true},
          {"counter", 2.2, 0.6, 0.9, S::Box, P::Wall, {"white", "wooden", "grey"}, true},
          {"stove", 0.6, 0.6, 0.9, S::Box, P::Wall, {"black", "silver"}, false},
          {"kitchen island", 1.6, 0.9, 0.9, S::Box, P::Centre, {"wooden", "white", "grey"}, false},
          {"trash can", 0.4, 0.4, 0.65, S::Cylinder, P::Wall, {"silver", "black"}, false}};
    case RoomType::LivingRoom:
      return {
          {"sofa",
           2.1,
           0.9,
           0.85,
           S::Box,
           P::Wall,
           {"blue", "grey", "red", "green", "brown", "beige"},
           true},
          {"coffee table", 1.1, 0.6, 0.45, S::Box, P::Centre, {"wooden", "white", "black"}, false},
          {"armchair",
           0.85,
           0.85,
           0.9,
           S::Box,
           P::Wall,
           {"red", "blue", "yellow", "green", "brown"},
           false},
          {"tv stand", 1.6, 0.45, 0.6, S::Box, P::Wall, {"black", "wooden"}, false},
          {"bookshelf", 1.0, 0.35, 1.9, S::Box, P::Wall, {"wooden", "white"}, false},
          {"plant", 0.55, 0.55, 1.3, S::Cylinder, P::Wall, {"green"}, false},
          {"painting",
           1.0,
           0.03,
           0.7,
           S::Box,
           P::Wall,
           {"blue", "orange", "red", "yellow"},
           false}};
    case RoomType::Bathroom:
      return {{"bathtub", 1.7, 0.75, 0.55, S::Box, P::Wall, {"white"}, true},
              {"toilet", 0.42, 0.7, 0.75, S::Box, P::Wall, {"white"}, true},
              {"sink", 0.8, 0.5, 0.85, S::Box, P::Wall, {"white", "wooden"}, false}};
    case RoomType::Hallway:
      return {{"plant", 0.5, 0.5, 1.2, S::Cylinder, P::Wall, {"green"}, false},
              {"bench", 1.2, 0.4, 0.45, S::Box, P::Wall, {"wooden", "black", "white"}, false},
              {"painting",
               0.9,
               0.03,
               0.6,
               S::Box,
               P::Wall,
               {"blue", "orange", "red", "yellow", "green"},
               false},
              {"side table", 0.6, 0.4, 0.8, S::Box, P::Wall, {"wooden", "white"}, false}};
    case RoomType::Office:
      return {{"desk", 1.4, 0.7, 0.75, S::Box, P::Wall, {"wooden", "white", "black"}, true},
              {"office chair",
               0.6,
               0.6,
               0.95,
               S::Cylinder,
               P::Centre,
               {"black", "grey", "blue"},
               false},
              {"bookshelf", 1.0, 0.35, 1.9, S::Box, P::Wall, {"wooden", "white"}, false},
              {"filing cabinet", 0.5, 0.6, 1.2, S::Box, P::Wall, {"grey", "black"}, false}};
    case RoomType::DiningRoom:
      return {
          {"dining table", 1.8, 0.95, 0.75, S::Box, P::Centre, {"wooden", "white", "black"}, true},
          {"cabinet", 1.2, 0.5, 1.0, S::Box, P::Wall, {"wooden", "white"}, false},
          {"plant", 0.5, 0.5, 1.2, S::Cylinder, P::Wall, {"green"}, false},
          {"painting", 1.0, 0.03, 0.7, S::Box, P::Wall, {"blue", "orange", "red"}, false}};
    case RoomType::LaundryRoom:
      return {{"washing machine", 0.6, 0.6, 0.85, S::Box, P::Wall, {"white"}, true},
              {"dryer", 0.6, 0.6, 0.85, S::Box, P::Wall, {"white", "grey"}, false},
              {"shelf", 1.0, 0.4, 1.6, S::Box, P::Wall, {"white", "wooden"}, false}};
  }
  return {};
}

double snap(double v) {
  return std::round(v * 20.0) / 20.0;
}  // 5 cm

struct Plan {
  std::vector<Rect> rects;
  std::vector<int> role;  // 0 side room, 1 hallway, 2 end living room, 3 outer (behind a side room)
  std::vector<int> inner;  // for outer rooms: the side room in front; else -1
};

// Split a length into room widths between lo and hi.
std::vector<double> split_length(Rng& rng, double length, double lo, double hi) {
  std::vector<double> widths;
  double left = length;
  while (left > hi) {
    const double w = snap(rng.uniform(lo, std::min(hi, left - lo)));
    widths.push_back(w);
    left -= w;
  }
  widths.push_back(left);
  return widths;
}

// Overlap of two rectangles' shared edge, if they touch along one: returns false otherwise.
// On success a/b are the ends of the shared segment.
bool shared_edge(const Rect& r, const Rect& s, Vec2* a, Vec2* b) {
  const double eps = 1e-6;
  if (std::abs(r.x1 - s.x0) < eps || std::abs(s.x1 - r.x0) < eps) {
    const double x = std::abs(r.x1 - s.x0) < eps ? r.x1 : r.x0;
    const double z0 = std::max(r.z0, s.z0), z1 = std::min(r.z1, s.z1);
    if (z1 - z0 < 1.2) return false;
    *a = {x, z0};
    *b = {x, z1};
    return true;
  }
  if (std::abs(r.z1 - s.z0) < eps || std::abs(s.z1 - r.z0) < eps) {
    const double z = std::abs(r.z1 - s.z0) < eps ? r.z1 : r.z0;
    const double x0 = std::max(r.x0, s.x0), x1 = std::min(r.x1, s.x1);
    if (x1 - x0 < 1.2) return false;
    *a = {x0, z};
    *b = {x1, z};
    return true;
  }
  return false;
}

Door make_door(Rng& rng, int ra, int rb, Vec2 a, Vec2 b, bool open_passage) {
  const double len = distance(a, b);
  Door door;
  door.room_a = ra;
  door.room_b = rb;
  door.open_passage = open_passage;
  const Vec2 dir = (b - a) * (1.0 / len);
  if (open_passage) {
    door.a = a + dir * 0.15;
    door.b = b - dir * 0.15;
  } else {
    const double width = snap(rng.uniform(0.85, 1.0));
    const double start = snap(rng.uniform(0.3, len - 0.3 - width));
    door.a = a + dir * start;
    door.b = a + dir * (start + width);
  }
  return door;
}

Plan make_plan(Rng& rng, double W, double D) {
  Plan plan;
  const double cw = snap(rng.uniform(1.3, 1.9));
  const double zc = snap(rng.uniform(0.4 * D, 0.6 * D));
  const bool end_room = rng.chance(0.55);
  const double xa = end_room ? snap(rng.uniform(4.5, 6.5)) : 0.0;
  const double za = snap(zc - cw / 2), zb = snap(zc + cw / 2);
  if (end_room) {
    plan.rects.push_back({0, 0, xa, D});
    plan.role.push_back(2);
    plan.inner.push_back(-1);
  }
  plan.rects.push_back({xa, za, W, zb});
  plan.role.push_back(1);
  plan.inner.push_back(-1);
  for (int side = 0; side < 2; ++side) {
    const double z0 = side == 0 ? 0.0 : zb, z1 = side == 0 ? za : D;
    double x = xa;
    for (double w : split_length(rng, W - xa, 2.8, 5.2)) {
      const double depth = z1 - z0;
      if (depth > 4.9 && rng.chance(0.5)) {
        const double inner_depth = snap(rng.uniform(2.5, depth - 2.2));
        const Rect inner =
            side == 0 ? Rect{x, z1 - inner_depth, x + w, z1} : Rect{x, z0, x + w, z0 + inner_depth};
        const Rect outer =
            side == 0 ? Rect{x, z0, x + w, z1 - inner_depth} : Rect{x, z0 + inner_depth, x + w, z1};
        plan.rects.push_back(inner);
        plan.role.push_back(0);
        plan.inner.push_back(-1);
        plan.rects.push_back(outer);
        plan.role.push_back(3);
        plan.inner.push_back(static_cast<int>(plan.rects.size()) - 2);
      } else {
        plan.rects.push_back({x, z0, x + w, z1});
        plan.role.push_back(0);
        plan.inner.push_back(-1);
      }
      x += w;
    }
  }
  return plan;
}

void assign_types(Rng& rng, const Plan& plan, std::vector<Room>* rooms) {
  std::vector<int> side;  // side and outer rooms
  bool have_living = false;
  for (size_t k = 0; k < plan.rects.size(); ++k) {
    Room& room = (*rooms)[k];
    if (plan.role[k] == 1)
      room.type = RoomType::Hallway;
    else if (plan.role[k] == 2) {
      room.type = RoomType::LivingRoom;
      have_living = true;
    } else
      side.push_back(static_cast<int>(k));
  }
  std::sort(side.begin(), side.end(),
            [&](int a, int b) { return plan.rects[a].area() < plan.rects[b].area(); });
  std::vector<RoomType> types;
  // Smallest rooms are bathrooms / laundry, the largest a living room, then the rest mixed.
  std::vector<RoomType> middle = {RoomType::Kitchen, RoomType::Bedroom,    RoomType::Bedroom,
                                  RoomType::Office,  RoomType::DiningRoom, RoomType::Bedroom,
                                  RoomType::Office,  RoomType::Bedroom,    RoomType::DiningRoom,
                                  RoomType::Bedroom, RoomType::Bathroom,   RoomType::Bedroom};
  const size_t n = side.size();
  std::vector<RoomType> assigned(n, RoomType::Bedroom);
  size_t lo = 0, hi = n;
  if (n > 0) assigned[lo++] = RoomType::Bathroom;
  if (n > 6) assigned[lo++] = RoomType::LaundryRoom;
  if (!have_living && hi > lo) assigned[--hi] = RoomType::LivingRoom;
  std::vector<RoomType> rest(middle.begin(),
                             middle.begin() + static_cast<long>(std::min(middle.size(), hi - lo)));
  while (rest.size() < hi - lo) rest.push_back(RoomType::Bedroom);
  const RoomType first = rest.empty() ? RoomType::Kitchen : rest.front();
  rng.shuffle(rest);
  // Keep a kitchen in every house.
  if (!rest.empty() && first == RoomType::Kitchen &&
      std::find(rest.begin(), rest.end(), RoomType::Kitchen) == rest.end())
    rest[0] = RoomType::Kitchen;
  for (size_t k = lo; k < hi; ++k) assigned[k] = rest[k - lo];
  for (size_t k = 0; k < n; ++k) (*rooms)[static_cast<size_t>(side[k])].type = assigned[k];
}

void style_rooms(Rng& rng, std::vector<Room>* rooms) {
  std::vector<int> order(wall_palette().size());
  for (size_t k = 0; k < order.size(); ++k) order[k] = static_cast<int>(k);
  rng.shuffle(order);
  for (size_t k = 0; k < rooms->size(); ++k) {
    Room& room = (*rooms)[k];
    const NamedColour& wc = wall_palette()[static_cast<size_t>(order[k % order.size()])];
    room.wall_colour = wc.rgb;
    room.wall_colour_name = wc.name;
    const auto jitter = [&](Rgb c, int amount) {
      const auto j = [&](uint8_t v) {
        return static_cast<uint8_t>(
            std::clamp(static_cast<int>(v) + rng.uniform_int(-amount, amount), 0, 255));
      };
      return Rgb{j(c.r), j(c.g), j(c.b)};
    };
    switch (room.type) {
      case RoomType::Kitchen:
      case RoomType::LaundryRoom:
        room.floor_pattern = FloorPattern::Tiles;
        room.floor_colour = jitter(rng.chance(0.5) ? Rgb{210, 205, 195} : Rgb{150, 150, 155}, 15);
        room.pattern_scale = snap(rng.uniform(0.3, 0.5));
        room.wall_pattern = rng.chance(0.5) ? WallPattern::Tiles : WallPattern::Plain;
        break;
      case RoomType::Bathroom:
        room.floor_pattern = FloorPattern::Tiles;
        room.floor_colour = jitter(rng.chance(0.5) ? Rgb{225, 225, 230} : Rgb{120, 150, 180}, 15);
        room.pattern_scale = rng.chance(0.5) ? 0.2 : 0.3;
        room.wall_pattern = WallPattern::Tiles;
        break;
      case RoomType::Bedroom:
        room.floor_pattern = rng.chance(0.6) ? FloorPattern::Carpet : FloorPattern::Wood;
        room.floor_colour = jitter(
            room.floor_pattern == FloorPattern::Carpet ? Rgb{150, 130, 120} : Rgb{160, 112, 70},
            30);
        room.pattern_scale = 0.15;
        room.wall_pattern = rng.chance(0.4) ? WallPattern::Stripes : WallPattern::Plain;
        break;
      case RoomType::Hallway:
        room.floor_pattern = FloorPattern::Wood;
        room.floor_colour = jitter({140, 96, 60}, 25);
        room.pattern_scale = 0.12;
        room.wall_pattern = rng.chance(0.5) ? WallPattern::Wainscot : WallPattern::Plain;
        break;
      case RoomType::DiningRoom:
      case RoomType::LivingRoom:
        room.floor_pattern = rng.chance(0.7) ? FloorPattern::Wood : FloorPattern::Stone;
        room.floor_colour = jitter(
            room.floor_pattern == FloorPattern::Wood ? Rgb{176, 128, 82} : Rgb{180, 170, 150}, 25);
        room.pattern_scale = room.floor_pattern == FloorPattern::Wood ? 0.18 : 0.6;
        room.wall_pattern = rng.chance(0.5) ? WallPattern::Wainscot : WallPattern::Plain;
        break;
      case RoomType::Office:
        room.floor_pattern = rng.chance(0.5) ? FloorPattern::Carpet : FloorPattern::Wood;
        room.floor_colour = jitter(
            room.floor_pattern == FloorPattern::Carpet ? Rgb{110, 120, 140} : Rgb{150, 104, 66},
            25);
        room.pattern_scale = 0.15;
        room.wall_pattern = rng.chance(0.5) ? WallPattern::Stripes : WallPattern::Plain;
        break;
    }
  }
}

// Walls: every distinct wall line, minus door openings; lintels above doors.
void build_walls(House* house) {
  struct Segment {
    bool along_x;  // the wall runs along x (constant z)
    double c, lo, hi;
  };
  std::vector<Segment> segments;
  for (const Room& room : house->rooms) {
    const Rect& r = room.rect;
    segments.push_back({true, r.z0, r.x0, r.x1});
    segments.push_back({true, r.z1, r.x0, r.x1});
    segments.push_back({false, r.x0, r.z0, r.z1});
    segments.push_back({false, r.x1, r.z0, r.z1});
  }
  // Merge overlapping collinear segments.
  std::sort(segments.begin(), segments.end(), [](const Segment& a, const Segment& b) {
    if (a.along_x != b.along_x) return a.along_x < b.along_x;
    if (std::abs(a.c - b.c) > 1e-6) return a.c < b.c;
    return a.lo < b.lo;
  });
  std::vector<Segment> merged;
  for (const Segment& s : segments) {
    if (!merged.empty() && merged.back().along_x == s.along_x &&
        std::abs(merged.back().c - s.c) < 1e-6 && s.lo <= merged.back().hi + 1e-6) {
      merged.back().hi = std::max(merged.back().hi, s.hi);
    } else {
      merged.push_back(s);
    }
  }
  const double t = kWallThickness / 2;
  const Rgb wall_rgb{230, 230, 225};
  for (const Segment& s : merged) {
    // Door openings on this line, sorted.
    std::vector<std::pair<double, double>> cuts;
    for (const Door& d : house->doors) {
      const bool along_x = std::abs(d.a.z - d.b.z) < 1e-6;
      if (along_x != s.along_x) continue;
      const double c = along_x ? d.a.z : d.a.x;
      if (std::abs(c - s.c) > 1e-6) continue;
      const double a = along_x ? std::min(d.a.x, d.b.x) : std::min(d.a.z, d.b.z);
      const double b = along_x ? std::max(d.a.x, d.b.x) : std::max(d.a.z, d.b.z);
      if (b <= s.lo || a >= s.hi) continue;
      cuts.push_back({a, b});
      if (!d.open_passage) {
        Solid lintel;
        lintel.kind = SolidKind::Lintel;
        lintel.box = along_x ? Rect{a, s.c - t, b, s.c + t} : Rect{s.c - t, a, s.c + t, b};
        lintel.y0 = kDoorHeight;
        lintel.y1 = house->ceiling_height;
        lintel.colour = wall_rgb;
        lintel.blocks_agent = false;
        house->solids.push_back(lintel);
      }
    }
    std::sort(cuts.begin(), cuts.end());
    double pos = s.lo - t;  // walls overlap at corners so that corners are closed
    const double end = s.hi + t;
    const auto emit = [&](double a, double b) {
      if (b - a < 1e-6) return;
      Solid wall;
      wall.kind = SolidKind::Wall;
      wall.box = s.along_x ? Rect{a, s.c - t, b, s.c + t} : Rect{s.c - t, a, s.c + t, b};
      wall.y0 = 0;
      wall.y1 = house->ceiling_height;
      wall.colour = wall_rgb;
      house->solids.push_back(wall);
    };
    for (const auto& cut : cuts) {
      emit(pos, cut.first);
      pos = std::max(pos, cut.second);
    }
    emit(pos, end);
  }
}

// Whether all door centres stay in one free component of the grid.
bool doors_connected(const NavGrid& grid, const House& house) {
  int count = 0;
  const std::vector<int> label = grid.components(&count);
  int first = -2;
  for (const Door& d : house.doors) {
    const Cell c = grid.cell_of((d.a + d.b) * 0.5);
    if (!grid.is_free(c.i, c.j)) return false;
    const int l = label[grid.index(c.i, c.j)];
    if (first == -2)
      first = l;
    else if (l != first)
      return false;
  }
  return true;
}

// The visible parts of a piece of furniture: a sofa is a seat and a backrest, a table a top
// on four legs, a plant a pot and its foliage. All parts lie within the footprint, so the
// navigation grid is the same as for a plain box. side: the wall it stands against (0: z0,
// 1: z1, 2: x0, 3: x1), -1 for none.
std::vector<Solid> furniture_parts(const std::string& name, const Solid& base, int side) {
  std::vector<Solid> parts;
  const Rect fp = base.bounds();
  // The strip of the footprint `depth` deep along the wall, and the rest.
  const auto split_at_wall = [&](double depth, Rect* strip, Rect* rest) {
    *strip = fp;
    *rest = fp;
    switch (side) {
      case 0:
        strip->z1 = fp.z0 + depth;
        rest->z0 = strip->z1;
        break;
      case 1:
        strip->z0 = fp.z1 - depth;
        rest->z1 = strip->z0;
        break;
      case 2:
        strip->x1 = fp.x0 + depth;
        rest->x0 = strip->x1;
        break;
      default:
        strip->x0 = fp.x1 - depth;
        rest->x1 = strip->x0;
        break;
    }
  };
  Solid part = base;
  if ((name == "sofa" || name == "armchair" || name == "bed") && side >= 0 &&
      base.shape == Shape::Box) {
    const bool bed = name == "bed";
    Rect back, seat;
    split_at_wall(bed ? 0.08 : 0.22, &back, &seat);
    part.box = seat;
    part.y1 = bed ? base.y1 : 0.45;
    parts.push_back(part);
    part.box = back;
    part.y1 = bed ? 1.0 : base.y1;
    if (bed) part.colour = {120, 84, 50};  // wooden headboard
    parts.push_back(part);
    return parts;
  }
  if (name == "dining table" || name == "coffee table" || name == "desk") {
    part.y0 = base.y1 - 0.05;
    parts.push_back(part);  // the top
    const double inset = 0.07;
    for (int k = 0; k < 4; ++k) {
      Solid leg = base;
      leg.shape = Shape::Cylinder;
      leg.radius = 0.035;
      leg.centre = {k % 2 ? fp.x1 - inset : fp.x0 + inset, k / 2 ? fp.z1 - inset : fp.z0 + inset};
      leg.y0 = 0;
      leg.y1 = base.y1 - 0.05;
      parts.push_back(leg);
    }
    return parts;
  }
  if (name == "plant" && base.shape == Shape::Cylinder) {
    Solid pot = base;
    pot.radius = base.radius * 0.6;
    pot.y1 = 0.35;
    pot.colour = {160, 84, 52};
    parts.push_back(pot);
    part.y0 = 0.35;
    parts.push_back(part);
    return parts;
  }
  parts.push_back(part);
  if (name == "tv stand") {
    Solid tv = base;
    const Vec2 c = fp.centre();
    const bool along_x = fp.width() > fp.depth();
    tv.box = along_x ? Rect{c.x - 0.55, c.z - 0.03, c.x + 0.55, c.z + 0.03}
                     : Rect{c.x - 0.03, c.z - 0.55, c.x + 0.03, c.z + 0.55};
    tv.y0 = base.y1;
    tv.y1 = base.y1 + 0.65;
    tv.colour = {20, 20, 24};
    parts.push_back(tv);
  }
  return parts;
}

void furnish(Rng& rng, House* house) {
  NavGrid grid = NavGrid::from_house(*house);
  const double inflate = NavGrid::kDefaultAgentRadius;
  for (const Room& room : house->rooms) {
    const Rect inner = room.rect.grown(-kWallThickness / 2 - 0.02);
    std::vector<Item> items = catalogue(room.type);
    std::vector<Item> chosen;
    for (const Item& it : items)
      if (it.required) chosen.push_back(it);
    std::vector<Item> optional;
    for (const Item& it : items)
      if (!it.required) optional.push_back(it);
    rng.shuffle(optional);
    const int extra = std::min(static_cast<int>(optional.size()),
                               rng.uniform_int(1, room.type == RoomType::Hallway ? 2 : 3));
    for (int k = 0; k < extra; ++k) chosen.push_back(optional[static_cast<size_t>(k)]);
    for (const Item& it : chosen) {
      for (int attempt = 0; attempt < 80; ++attempt) {
        Solid s;
        s.kind = SolidKind::Furniture;
        s.shape = it.shape;
        const bool flat = it.d < 0.05;  // paintings hang on the wall
        s.y0 = flat ? 1.25 : 0.0;
        s.y1 = s.y0 + it.h;
        s.blocks_agent = !flat;
        const NamedColour nc = colour(rng.pick(it.colours));
        s.colour = nc.rgb;
        Rect fp;
        int side = -1;
        if (it.placement == Placement::Centre) {
          const bool rotate = rng.chance(0.5);
          const double w = rotate ? it.d : it.w, d = rotate ? it.w : it.d;
          if (inner.width() < w + 1.6 || inner.depth() < d + 1.6) break;
          const double cx = rng.uniform(inner.x0 + 0.8 + w / 2, inner.x1 - 0.8 - w / 2);
          const double cz = rng.uniform(inner.z0 + 0.8 + d / 2, inner.z1 - 0.8 - d / 2);
          fp = {cx - w / 2, cz - d / 2, cx + w / 2, cz + d / 2};
        } else {
          side = rng.uniform_int(0, 3);  // 0: z0 wall, 1: z1, 2: x0, 3: x1
          const bool along_x = side < 2;
          const double span = along_x ? inner.width() : inner.depth();
          if (span < it.w + 0.1) continue;
          const double lo = (along_x ? inner.x0 : inner.z0) + 0.05;
          const double p = rng.uniform(lo, lo + span - it.w - 0.1);
          if (along_x) {
            fp = side == 0 ? Rect{p, inner.z0, p + it.w, inner.z0 + it.d}
                           : Rect{p, inner.z1 - it.d, p + it.w, inner.z1};
          } else {
            fp = side == 2 ? Rect{inner.x0, p, inner.x0 + it.d, p + it.w}
                           : Rect{inner.x1 - it.d, p, inner.x1, p + it.w};
          }
        }
        if (it.shape == Shape::Cylinder) {
          s.centre = fp.centre();
          s.radius = std::min(fp.width(), fp.depth()) / 2;
        } else {
          s.box = fp;
        }
        // Keep off doorways and other furniture.
        bool clash = false;
        for (const Door& d : house->doors) {
          const bool along_x = std::abs(d.a.z - d.b.z) < 1e-6;
          const double gx = along_x ? 0.25 : 1.0, gz = along_x ? 1.0 : 0.25;
          const Rect zone{std::min(d.a.x, d.b.x) - gx, std::min(d.a.z, d.b.z) - gz,
                          std::max(d.a.x, d.b.x) + gx, std::max(d.a.z, d.b.z) + gz};
          if (zone.overlaps(s.bounds())) clash = true;
        }
        for (const Solid& o : house->solids)
          if (o.kind == SolidKind::Furniture && o.bounds().grown(0.08).overlaps(s.bounds()))
            clash = true;
        if (clash) continue;
        NavGrid trial = grid;
        if (s.blocks_agent) {
          trial.block_solid(s, inflate);
          if (!doors_connected(trial, *house)) continue;
        }
        grid = trial;
        Furniture f;
        f.name = it.name;
        f.colour_name = nc.name;
        f.room = room.id;
        f.solid = static_cast<int>(house->solids.size());
        f.centre = s.bounds().centre();
        s.furniture = static_cast<int>(house->furniture.size());
        for (const Solid& part : furniture_parts(it.name, s, side)) {
          f.height = std::max(f.height, part.y1);
          house->solids.push_back(part);
        }
        house->furniture.push_back(f);
        break;
      }
    }
  }
}

}  // namespace

uint64_t house_seed(int number) {
  return derive_seed(0xED6E71A5u, static_cast<uint64_t>(number));
}

House generate_house(int number) {
  House house;
  house.number = number;
  house.seed = house_seed(number);
  Rng rng(house.seed);
  const double W = snap(rng.uniform(14.0, 22.0));
  const double D = snap(rng.uniform(9.5, 14.0));
  house.bounds = {0, 0, W, D};
  house.ceiling_height = snap(rng.uniform(2.5, 2.9));
  const Plan plan = make_plan(rng, W, D);
  for (size_t k = 0; k < plan.rects.size(); ++k) {
    Room room;
    room.id = static_cast<int>(k);
    room.rect = plan.rects[k];
    house.rooms.push_back(room);
  }
  assign_types(rng, plan, &house.rooms);
  style_rooms(rng, &house.rooms);
  // Doors: side rooms and the living room to the hallway, outer rooms to their inner room,
  // a few extra doors between neighbours.
  int hallway = -1;
  for (size_t k = 0; k < plan.role.size(); ++k)
    if (plan.role[k] == 1) hallway = static_cast<int>(k);
  for (size_t k = 0; k < plan.rects.size(); ++k) {
    const int ki = static_cast<int>(k);
    Vec2 a, b;
    if (plan.role[k] == 0 || plan.role[k] == 2) {
      if (shared_edge(plan.rects[k], plan.rects[static_cast<size_t>(hallway)], &a, &b))
        house.doors.push_back(make_door(rng, ki, hallway, a, b, plan.role[k] == 2));
    } else if (plan.role[k] == 3) {
      if (shared_edge(plan.rects[k], plan.rects[static_cast<size_t>(plan.inner[k])], &a, &b))
        house.doors.push_back(make_door(rng, ki, plan.inner[k], a, b, false));
    }
  }
  for (size_t k = 0; k < plan.rects.size(); ++k) {
    for (size_t m = k + 1; m < plan.rects.size(); ++m) {
      if (plan.role[k] == 1 || plan.role[m] == 1) continue;
      bool exists = false;
      for (const Door& d : house.doors)
        if ((d.room_a == static_cast<int>(k) && d.room_b == static_cast<int>(m)) ||
            (d.room_a == static_cast<int>(m) && d.room_b == static_cast<int>(k)))
          exists = true;
      Vec2 a, b;
      if (exists || !shared_edge(plan.rects[k], plan.rects[m], &a, &b)) continue;
      // Rooms not reachable from the hallway (side rooms beside the living room) need a door.
      if (rng.chance(0.2))
        house.doors.push_back(
            make_door(rng, static_cast<int>(k), static_cast<int>(m), a, b, false));
    }
  }
  build_walls(&house);
  furnish(rng, &house);
  return house;
}

const std::vector<std::string>& furniture_names() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> all;
    for (int t = 0; t < kRoomTypeCount; ++t)
      for (const Item& item : catalogue(static_cast<RoomType>(t)))
        if (std::find(all.begin(), all.end(), item.name) == all.end()) all.push_back(item.name);
    return all;
  }();
  return names;
}

const std::vector<std::string>& colour_names() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> all;
    for (const auto* palette : {&object_palette(), &wall_palette()})
      for (const NamedColour& c : *palette)
        if (std::find(all.begin(), all.end(), c.name) == all.end()) all.push_back(c.name);
    return all;
  }();
  return names;
}

}  // namespace edgevln::sim
