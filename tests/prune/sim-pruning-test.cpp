// Pruning on observations from the embedded simulator (docs/simulator.md's camera), and a
// measurement over simulator episodes that runs only when EDGEVLN_PRUNE_MEASURE is set.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <set>
#include <string>

#include "eval/episode-generator.h"
#include "prune/cell-geometry.h"
#include "prune/voxel-pruner.h"
#include "sim/camera.h"
#include "sim/environment.h"
#include "sim/geometry.h"
#include "sim/random.h"
#include "sim/scene.h"
#include "sim/shortest-path-follower.h"

namespace edgevln::prune {
namespace {

constexpr int kGrid = 14;  // StreamVLN: 196 tokens a frame

// A free spot near the centre of house 1000's living room.
sim::AgentState living_room_spot(const sim::Scene& scene, double yaw) {
  for (const sim::Room& room : scene.house.rooms) {
    if (room.type != sim::RoomType::LivingRoom) continue;
    sim::Cell cell;
    if (!scene.grid.nearest_free(room.rect.centre(), 2.0, &cell)) continue;
    const sim::Vec2 p = scene.grid.centre_of(cell.i, cell.j);
    sim::AgentState s;
    s.position = {p.x, 0, p.z};
    s.yaw = yaw;
    return s;
  }
  ADD_FAILURE() << "house 1000 has no reachable living room";
  return {};
}

double kept_fraction(const PruneResult& r, size_t frame) {
  return static_cast<double>(r.kept_rows[frame].size()) / (kGrid * kGrid);
}

TEST(SimPruning, StandingStillPrunesTurningKeepsTheNewView) {
  const auto scene = sim::load_scene(sim::house_scene_id(1000));
  const sim::CameraConfig camera;  // 640 x 480, HFOV 79°, as StreamVLN's evaluation
  sim::AgentState state = living_room_spot(*scene, 0.4);
  // Steps 0-2 standing still, steps 3-4 after a 90° left turn (six 15° turns), step 5
  // standing still again: one bucket (K = 16).
  std::vector<CellVoxels> cells;
  for (int step = 0; step < 6; ++step) {
    if (step == 3) state.yaw += sim::kPi / 2;
    cells.push_back(compute_cell_voxels(scene->renderer.observe(state, camera), kGrid, {}));
  }
  int valid = 0;
  for (bool v : cells[0].valid) valid += v ? 1 : 0;
  EXPECT_GT(valid, 150) << "the rendered room should give most cells a depth";

  // Standing still: the two older frames repeat the third and are dropped.
  const PruneResult still = prune_memory({{0, &cells[0]}, {1, &cells[1]}, {2, &cells[2]}}, {});
  EXPECT_TRUE(still.dropped[0]);
  EXPECT_TRUE(still.dropped[1]);
  EXPECT_FALSE(still.dropped[2]);
  EXPECT_LT(still.stats.tokens_kept, still.stats.tokens_in);
  EXPECT_EQ(still.stats.tokens_kept, kGrid * kGrid);

  // After the turn: the pre-turn view shares (almost) no voxel with the turned one, so frame 2
  // keeps nearly everything; the turned frames 3-5 collapse onto the newest.
  std::vector<MemoryFrame> frames;
  for (int step = 0; step < 6; ++step) frames.push_back({step, &cells[static_cast<size_t>(step)]});
  const PruneResult turn = prune_memory(frames, {});
  EXPECT_FALSE(turn.dropped[2]);
  EXPECT_GE(kept_fraction(turn, 2), 0.95);
  EXPECT_TRUE(turn.dropped[0] && turn.dropped[1] && turn.dropped[3] && turn.dropped[4]);
  EXPECT_EQ(turn.kept_rows[5].size(), static_cast<size_t>(kGrid * kGrid));
  EXPECT_EQ(turn.stats.frames_dropped, 4);
}

// --- Measurement (EDGEVLN_PRUNE_MEASURE=N: N trajectories of val_unseen) ------------------
// Two drivers of the camera: the expert's recorded actions, and a "wandering" expert that
// replaces each action with a random one with probability EDGEVLN_PRUNE_NOISE (default 0.3),
// a stand-in for a model that hesitates, turns back and forth and takes longer (500 steps at
// most, as the evaluator). Prints the share of re-injected memory tokens removed per setting.

struct Setting {
  float voxel;
  int k;
  float theta;
};

// The driver's memory at each window start t0 (StreamVLN's slice(0, t0, t0 // 8)): steps 0, s,
// ..., 7s with s = t0 / 8.
std::vector<int> memory_steps(int t0) {
  std::vector<int> steps;
  const int s = t0 / 8;
  for (int i = 0; i < 8; ++i) steps.push_back(i * s);
  return steps;
}

// Depth-and-pose observations of one episode, one per step before its action.
std::vector<Observation> run_episode(const eval::Episode& ep, const std::vector<int>& expert,
                                     double noise, uint64_t seed) {
  const sim::CameraConfig camera;
  sim::Environment env(sim::load_scene(ep.scene_id));
  sim::AgentState start;
  start.position = ep.start_position;
  start.yaw = sim::quaternion_to_yaw(ep.start_rotation);
  env.reset(start, ep.goal_position);
  const sim::ShortestPathFollower follower(env.goal_field());
  sim::Rng rng(seed);
  std::vector<Observation> out;
  for (size_t t = 0; t < 500; ++t) {
    out.push_back(env.observe(camera));
    out.back().rgb = Image{};  // only depth and pose matter here
    Action a = noise > 0 ? follower.next_action(env.state())
                         : static_cast<Action>(t < expert.size() ? expert[t] : 0);
    if (noise > 0 && rng.chance(noise)) a = static_cast<Action>(rng.uniform_int(1, 3));
    if (a == Action::Stop) break;
    env.step(a);
  }
  return out;
}

TEST(SimPruning, MeasureEpisodes) {
  const char* env = std::getenv("EDGEVLN_PRUNE_MEASURE");
  if (!env) GTEST_SKIP() << "set EDGEVLN_PRUNE_MEASURE=N to measure N trajectories";
  const int trajectories = std::atoi(env);
  const char* noise_env = std::getenv("EDGEVLN_PRUNE_NOISE");
  const double noise = noise_env ? std::atof(noise_env) : 0.3;
  eval::EpisodesOptions eo;
  eo.split = "val_unseen";
  eo.count = 3 * trajectories;
  eo.progress = false;
  eval::GroundTruthMap truth;
  const eval::EpisodeSet set = eval::generate_episodes(eo, &truth);

  std::vector<Setting> settings;
  for (float v : {0.1f, 0.25f, 0.5f})
    for (int k : {8, 16, 32, 64, 1 << 20})
      for (float t : {0.0f, 0.25f, 0.5f}) settings.push_back({v, k, t});
  for (double agent_noise : {0.0, noise}) {
    std::vector<PruneStats> totals(settings.size());
    // Removed share of the default setting by window start: 32, 64, 96, >= 128.
    std::vector<PruneStats> by_t0(4);
    std::set<int64_t> seen_trajectories;
    int windows = 0, steps_total = 0, episodes = 0;
    double cells_ms = 0, prune_ms = 0;  // the default setting's cost
    int cells_calls = 0;
    const auto ms_since = [](std::chrono::steady_clock::time_point t) {
      return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t)
          .count();
    };
    for (const eval::Episode& ep : set.episodes) {
      if (!seen_trajectories.insert(ep.trajectory_id).second) continue;
      ++episodes;
      const std::vector<Observation> obs = run_episode(
          ep, truth.at(ep.episode_id).actions, agent_noise, static_cast<uint64_t>(ep.episode_id));
      const int n = static_cast<int>(obs.size());
      steps_total += n;
      for (size_t si = 0; si < settings.size(); ++si) {
        PruneOptions o;
        o.voxel_size_m = settings[si].voxel;
        o.bucket_steps = settings[si].k;
        o.min_kept_fraction = settings[si].theta;
        const bool is_default = o.voxel_size_m == PruneOptions{}.voxel_size_m &&
                                o.bucket_steps == PruneOptions{}.bucket_steps &&
                                o.min_kept_fraction == PruneOptions{}.min_kept_fraction;
        std::map<int, CellVoxels> cache;
        for (int t0 = 32; t0 < n; t0 += 32) {
          if (si == 0) ++windows;
          std::vector<MemoryFrame> frames;
          for (int t : memory_steps(t0)) {
            auto it = cache.find(t);
            if (it == cache.end()) {
              const auto t_start = std::chrono::steady_clock::now();
              it = cache.emplace(t, compute_cell_voxels(obs[static_cast<size_t>(t)], kGrid, o))
                       .first;
              if (is_default) {
                cells_ms += ms_since(t_start);
                ++cells_calls;
              }
            }
            frames.push_back({t, &it->second});
          }
          const auto t_prune = std::chrono::steady_clock::now();
          const PruneStats s = prune_memory(frames, o).stats;
          if (is_default) prune_ms += ms_since(t_prune);
          for (PruneStats* total : {&totals[si], is_default ? &by_t0[std::min(t0 / 32 - 1, 3)]
                                                            : static_cast<PruneStats*>(nullptr)}) {
            if (!total) continue;
            total->tokens_in += s.tokens_in;
            total->tokens_kept += s.tokens_kept;
            total->frames_in += s.frames_in;
            total->frames_dropped += s.frames_dropped;
          }
        }
      }
    }
    const auto pct = [](int part, int whole) { return whole ? 100.0 * part / whole : 0.0; };
    std::printf("\nagent noise %.2f: %d trajectories, %d steps, %d memory re-injections\n",
                agent_noise, episodes, steps_total, windows);
    std::printf(
        "defaults: compute_cell_voxels %.2f ms a 640x480 frame, prune_memory %.3f ms a "
        "re-injection\n",
        cells_calls ? cells_ms / cells_calls : 0.0, windows ? prune_ms / windows : 0.0);
    std::printf("defaults by window start t0 = 32 / 64 / 96 / >=128: removed");
    for (const PruneStats& s : by_t0)
      std::printf(" %.1f%% (%d)", pct(s.tokens_in - s.tokens_kept, s.tokens_in), s.frames_in / 8);
    std::printf("\nvoxel_m  K        theta  removed_%%  frames_dropped_%%\n");
    for (size_t si = 0; si < settings.size(); ++si) {
      const PruneStats& s = totals[si];
      std::printf("%-8.2f %-8d %-6.2f %-10.1f %.1f\n", static_cast<double>(settings[si].voxel),
                  settings[si].k, static_cast<double>(settings[si].theta),
                  pct(s.tokens_in - s.tokens_kept, s.tokens_in),
                  pct(s.frames_dropped, s.frames_in));
    }
  }
}

}  // namespace
}  // namespace edgevln::prune
