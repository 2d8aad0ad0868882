#include "sim/renderer.h"

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace edgevln::sim {
namespace {

constexpr double kRoomCell = 0.1;

double hash01(int a, int b, uint32_t seed) {
  uint32_t h = static_cast<uint32_t>(a) * 73856093u ^ static_cast<uint32_t>(b) * 19349663u ^
               seed * 83492791u;
  h ^= h >> 13;
  h *= 0x5bd1e995u;
  h ^= h >> 15;
  return static_cast<double>(h & 0xffffffu) / 16777216.0;
}

double frac(double v) {
  return v - std::floor(v);
}
int ifloor(double v) {
  return static_cast<int>(std::floor(v));
}

struct Colour {
  double r, g, b;
};
Colour of(Rgb c) {
  return {static_cast<double>(c.r), static_cast<double>(c.g), static_cast<double>(c.b)};
}
Colour scale(Colour c, double s) {
  return {c.r * s, c.g * s, c.b * s};
}
Colour mix(Colour a, Colour b, double t) {
  return {a.r + (b.r - a.r) * t, a.g + (b.g - a.g) * t, a.b + (b.b - a.b) * t};
}

// A solid crossed by a column's horizontal ray: [te, tx] in z-depth, the face normal at entry.
struct Crossing {
  double te, tx;
  double nx, nz;
  bool inside;  // the camera stands within the footprint (under a lintel)
  int solid;
  int room;  // room on the camera's side of a wall face
};

// A wall face along the wall's long axis is a room's wall; an end face is a door jamb.
bool long_wall_face(const Solid& s, const Crossing& h) {
  return (std::abs(h.nx) > 0.5) == (s.box.width() < s.box.depth());
}

Colour floor_colour(const Room& room, double x, double z, uint32_t seed) {
  const Colour base = of(room.floor_colour);
  const double s = room.pattern_scale;
  switch (room.floor_pattern) {
    case FloorPattern::Wood: {
      const int row = ifloor(z / s);
      const double off = hash01(row, 7, seed) * 1.5;
      const int col = ifloor((x + off) / 1.5);
      double f = 0.85 + 0.2 * hash01(row, col, seed);
      if (frac(z / s) < 0.06 || frac((x + off) / 1.5) < 0.008) f *= 0.62;
      return scale(base, f);
    }
    case FloorPattern::Tiles: {
      const double fx = frac(x / s), fz = frac(z / s);
      if (fx < 0.04 || fz < 0.04) return mix(base, {200, 200, 200}, 0.5);
      return scale(base, ((ifloor(x / s) + ifloor(z / s)) & 1) ? 0.93 : 1.0);
    }
    case FloorPattern::Carpet:
      return scale(base, 0.9 + 0.12 * hash01(ifloor(x / 0.02), ifloor(z / 0.02), seed));
    case FloorPattern::Stone: {
      const double fx = frac(x / s), fz = frac(z / s);
      if (fx < 0.025 || fz < 0.025) return scale(base, 0.6);
      return scale(base, 0.85 + 0.18 * hash01(ifloor(x / s), ifloor(z / s), seed));
    }
  }
  return base;
}

Colour wall_colour(const Room& room, double along, double y, uint32_t seed) {
  const Colour base = of(room.wall_colour);
  const Colour trim{238, 236, 228};
  if (y < 0.08) return scale(trim, 0.9);
  switch (room.wall_pattern) {
    case WallPattern::Plain:
      return scale(base, 0.985 + 0.015 * hash01(ifloor(along / 0.4), ifloor(y / 0.4), seed));
    case WallPattern::Stripes:
      return scale(base, (ifloor(along / 0.15) & 1) ? 0.86 : 1.0);
    case WallPattern::Wainscot:
      if (y > 0.88 && y < 0.93) return trim;
      if (y <= 0.88) return scale(base, frac(along / 0.6) < 0.03 ? 0.55 : 0.72);
      return base;
    case WallPattern::Tiles:
      if (y > 1.4) return base;
      if (frac(along / 0.2) < 0.05 || frac(y / 0.2) < 0.05) return scale(trim, 0.8);
      return mix(base, trim, 0.45);
  }
  return base;
}

}  // namespace

Renderer::Renderer(const House& house) : house_(house) {
  grid_bounds_ = house.bounds.grown(0.5);
  grid_w_ = static_cast<int>(std::ceil(grid_bounds_.width() / kRoomCell));
  grid_h_ = static_cast<int>(std::ceil(grid_bounds_.depth() / kRoomCell));
  room_grid_.assign(static_cast<size_t>(grid_w_) * static_cast<size_t>(grid_h_), -1);
  for (int j = 0; j < grid_h_; ++j)
    for (int i = 0; i < grid_w_; ++i)
      room_grid_[static_cast<size_t>(j) * static_cast<size_t>(grid_w_) + static_cast<size_t>(i)] =
          house.room_at(
              {grid_bounds_.x0 + (i + 0.5) * kRoomCell, grid_bounds_.z0 + (j + 0.5) * kRoomCell});
  furniture_surface_.assign(house.solids.size(), kNoLabel);
  furniture_colour_.assign(house.solids.size(), kNoLabel);
  for (size_t si = 0; si < house.solids.size(); ++si) {
    const int f = house.solids[si].furniture;
    if (house.solids[si].kind != SolidKind::Furniture || f < 0) continue;
    furniture_surface_[si] = furniture_class(house.furniture[static_cast<size_t>(f)].name);
    furniture_colour_[si] = colour_class(house.furniture[static_cast<size_t>(f)].colour_name);
  }
}

int Renderer::room_lookup(Vec2 p) const {
  const int i = ifloor((p.x - grid_bounds_.x0) / kRoomCell),
            j = ifloor((p.z - grid_bounds_.z0) / kRoomCell);
  if (i < 0 || j < 0 || i >= grid_w_ || j >= grid_h_) return -1;
  return room_grid_[static_cast<size_t>(j) * static_cast<size_t>(grid_w_) + static_cast<size_t>(i)];
}

Observation Renderer::observe(const AgentState& state, const CameraConfig& camera) const {
  Observation obs;
  render(state, camera, &obs.rgb, &obs.depth);
  obs.has_depth = true;
  obs.has_pose = true;
  obs.camera_to_world = camera_pose(state, camera);
  obs.intrinsics = camera_intrinsics(camera);
  return obs;
}

void Renderer::render(const AgentState& state, const CameraConfig& camera, Image* rgb,
                      DepthImage* depth, SurfaceLabels* labels) const {
  const Intrinsics k = camera_intrinsics(camera);
  const int W = camera.width, H = camera.height;
  if (rgb) {
    rgb->width = W;
    rgb->height = H;
    rgb->rgb.assign(static_cast<size_t>(W) * static_cast<size_t>(H) * 3, 0);
  }
  if (depth) {
    depth->width = W;
    depth->height = H;
    depth->metres.assign(static_cast<size_t>(W) * static_cast<size_t>(H), 0.0f);
  }
  if (labels) {
    labels->width = W;
    labels->height = H;
    for (auto* plane : {&labels->surface, &labels->room, &labels->colour})
      plane->assign(static_cast<size_t>(W) * static_cast<size_t>(H), kNoLabel);
  }
  const auto room_type = [&](int room) {
    return room >= 0 ? static_cast<uint8_t>(house_.rooms[static_cast<size_t>(room)].type)
                     : kNoLabel;
  };
  const double ch = state.position[1] + camera.height_m;  // camera height in world
  const double floor_y = state.position[1], ceil_y = state.position[1] + house_.ceiling_height;
  const Vec2 c = floor_point(state.position);
  const Vec2 fwd = heading_vector(state.yaw);
  const Vec2 right{std::cos(state.yaw), -std::sin(state.yaw)};
  const uint32_t seed = static_cast<uint32_t>(house_.seed);
  // Light: from above, front-left; ambient keeps faces turned away readable.
  const double lx = 0.517, ly = 0.776, lz = 0.362;
  std::vector<Crossing> hits;
  hits.reserve(house_.solids.size());
  for (int u = 0; u < W; ++u) {
    const double a = (u + 0.5 - k.cx) / k.fx;
    const Vec2 d = fwd + right * a;  // horizontal ray, scaled so t is z-depth
    hits.clear();
    double nearest_wall = 1e30;
    for (size_t si = 0; si < house_.solids.size(); ++si) {
      const Solid& s = house_.solids[si];
      Crossing h{0, 0, 0, 0, false, static_cast<int>(si), -1};
      if (s.shape == Shape::Box) {
        double t0 = -1e30, t1 = 1e30, nx = 0, nz = 0;
        if (std::abs(d.x) < 1e-12) {
          if (c.x < s.box.x0 || c.x > s.box.x1) continue;
        } else {
          double ta = (s.box.x0 - c.x) / d.x, tb = (s.box.x1 - c.x) / d.x;
          if (ta > tb) std::swap(ta, tb);
          t0 = ta;
          t1 = tb;
          nx = d.x > 0 ? -1 : 1;
        }
        if (std::abs(d.z) < 1e-12) {
          if (c.z < s.box.z0 || c.z > s.box.z1) continue;
        } else {
          double ta = (s.box.z0 - c.z) / d.z, tb = (s.box.z1 - c.z) / d.z;
          if (ta > tb) std::swap(ta, tb);
          if (ta > t0) {
            t0 = ta;
            nx = 0;
            nz = d.z > 0 ? -1 : 1;
          }
          t1 = std::min(t1, tb);
        }
        if (t0 > t1 || t1 <= 0) continue;
        h.te = t0;
        h.tx = t1;
        h.nx = nx;
        h.nz = nz;
      } else {
        const Vec2 o = c - s.centre;
        const double A = dot(d, d), B = 2 * dot(o, d), C = dot(o, o) - s.radius * s.radius;
        const double disc = B * B - 4 * A * C;
        if (disc <= 0) continue;
        const double sq = std::sqrt(disc);
        const double t0 = (-B - sq) / (2 * A), t1 = (-B + sq) / (2 * A);
        if (t1 <= 0) continue;
        h.te = t0;
        h.tx = t1;
        const Vec2 p = c + d * t0 - s.centre;
        h.nx = p.x / s.radius;
        h.nz = p.z / s.radius;
      }
      if (h.te < 0) {
        h.te = 0;
        h.inside = true;
      }
      if (h.te >= nearest_wall) continue;
      if (s.kind == SolidKind::Wall && !h.inside) nearest_wall = h.te;
      hits.push_back(h);
    }
    hits.erase(std::remove_if(hits.begin(), hits.end(),
                              [&](const Crossing& h) { return h.te > nearest_wall; }),
               hits.end());
    std::sort(hits.begin(), hits.end(), [](const Crossing& x, const Crossing& y) {
      return x.te < y.te || (x.te == y.te && x.solid < y.solid);
    });
    for (Crossing& h : hits) {
      const Vec2 p = c + d * h.te + Vec2{h.nx, h.nz} * 0.08;
      h.room = room_lookup(p);
    }
    for (int v = 0; v < H; ++v) {
      const double sl = -(v + 0.5 - k.cy) / k.fy;  // height change per metre of z-depth
      double best = 1e30;
      int kind = 0;  // 0 none, 1 floor, 2 ceiling, 3 solid side, 4 solid top/bottom
      const Crossing* hit = nullptr;
      if (sl < 0) {
        best = (floor_y - ch) / sl;
        kind = 1;
      } else if (sl > 0) {
        best = (ceil_y - ch) / sl;
        kind = 2;
      }
      for (const Crossing& h : hits) {
        if (h.te >= best) break;
        const Solid& s = house_.solids[static_cast<size_t>(h.solid)];
        double lo, hi;
        if (sl == 0) {
          if (ch < s.y0 || ch > s.y1) continue;
          lo = -1e30;
          hi = 1e30;
        } else {
          lo = (s.y0 - ch) / sl;
          hi = (s.y1 - ch) / sl;
          if (lo > hi) std::swap(lo, hi);
        }
        // Parts of one piece of furniture may nest (legs under a table top), so the first
        // crossing that is hit is not always the nearest hit: keep the minimum.
        const double t = std::max(h.te, lo);
        if (t <= std::min(h.tx, hi) && t < best) {
          best = t;
          hit = &h;
          kind = (t == h.te && !h.inside) ? 3 : 4;
        }
      }
      const size_t px = static_cast<size_t>(v) * static_cast<size_t>(W) + static_cast<size_t>(u);
      if (depth) {
        double z = best;
        if (kind == 0 || z > camera.max_depth_m) z = camera.max_depth_m;
        if (z < camera.min_depth_m) z = camera.min_depth_m;
        depth->metres[px] = static_cast<float>(z);
      }
      const Vec2 p = c + d * best;
      if (labels && kind != 0) {
        uint8_t surface = kind == 1 ? kFloor : kCeiling, colour = kNoLabel;
        int room = -1;
        if (kind >= 3) {
          const Solid& s = house_.solids[static_cast<size_t>(hit->solid)];
          const bool long_face = kind == 3 && s.kind == SolidKind::Wall && long_wall_face(s, *hit);
          if (s.kind == SolidKind::Furniture) {
            surface = furniture_surface_[static_cast<size_t>(hit->solid)];
            colour = furniture_colour_[static_cast<size_t>(hit->solid)];
            room = s.furniture >= 0 ? house_.furniture[static_cast<size_t>(s.furniture)].room : -1;
          } else if (long_face && hit->room >= 0) {
            surface = kWall;
            room = hit->room;
            colour = colour_class(house_.rooms[static_cast<size_t>(room)].wall_colour_name);
          } else {
            surface = kDoorFrame;
            room = hit->room;
          }
        }
        if (room < 0) room = room_lookup(p);
        labels->surface[px] = surface;
        labels->room[px] = room_type(room);
        labels->colour[px] = colour;
      }
      if (!rgb) continue;
      const double y = ch + sl * best;
      Colour col{0, 0, 0};
      double shade = 1.0;
      if (kind == 1) {
        const int r = room_lookup(p);
        col = r >= 0 ? floor_colour(house_.rooms[static_cast<size_t>(r)], p.x, p.z, seed)
                     : Colour{90, 90, 90};
        shade = 0.62 + 0.38 * (0.5 + 0.5 * ly);
      } else if (kind == 2) {
        col = {232, 232, 226};
        shade = 0.8;
      } else if (kind >= 3) {
        const Solid& s = house_.solids[static_cast<size_t>(hit->solid)];
        if (kind == 3) {
          shade = 0.62 + 0.38 * (0.5 + 0.5 * (lx * hit->nx + lz * hit->nz));
          if (s.kind == SolidKind::Furniture) {
            col = of(s.colour);
            if (s.y1 - y < 0.03 || y - s.y0 < 0.02) col = scale(col, 0.7);  // edges read as lines
          } else {
            if (long_wall_face(s, *hit) && hit->room >= 0) {
              const double along = std::abs(hit->nx) > 0.5 ? p.z : p.x;
              col = wall_colour(house_.rooms[static_cast<size_t>(hit->room)], along, y - floor_y,
                                seed);
            } else {
              col = {226, 222, 212};
            }
            if (y - floor_y < 0.3)
              shade *= 0.85 + 0.5 * (y - floor_y);  // ambient occlusion at the floor
          }
        } else {
          const bool top = std::abs(y - s.y1) < std::abs(y - s.y0);
          col = s.kind == SolidKind::Furniture ? of(s.colour) : Colour{226, 222, 212};
          shade = top ? 0.62 + 0.38 * (0.5 + 0.5 * ly) : 0.6;
        }
      }
      shade /= 1.0 + 0.025 * best;
      const auto to8 = [](double x) { return static_cast<uint8_t>(std::clamp(x, 0.0, 255.0)); };
      rgb->rgb[px * 3 + 0] = to8(col.r * shade);
      rgb->rgb[px * 3 + 1] = to8(col.g * shade);
      rgb->rgb[px * 3 + 2] = to8(col.b * shade);
    }
  }
}

}  // namespace edgevln::sim
