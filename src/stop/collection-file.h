// A stop-head feature collection (docs/file-formats.md, "Stop-head collection"): closed-loop
// rollouts of a frozen backbone, with per model call what the heads read and what labels them.
// A directory holds one or more shards, each three files:
//   collection{-shard-i-of-N}.json  the backbone, the taps, the run's arguments
//   episodes{-shard-i-of-N}.jsonl   one line per episode: decisions, labels, trajectory, result
//   features{-shard-i-of-N}.f32     little-endian F32 rows: per episode the instruction row,
//                                   then per decision [tap layers ..., tower mean]
// Appends are durable per episode (features first, then the line that indexes them), so a run
// killed at any moment resumes with no episode lost, torn or counted twice.
#pragma once

#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

#include "eval/episode.h"
#include "eval/results.h"

namespace edgevln::stop {

struct CollectionMeta {
  std::string source = "own";  // "own": the backbone drives; "expert": the expert drives
  std::string episodes;        // the episodes file
  std::string shard = "0/1";
  int limit = 0;
  std::string llm, llm_sha256, vision, vision_sha256;
  int llm_width = 0, llm_layers = 0, tower_width = 0;
  std::vector<int> tap_layers;
  nlohmann::json run = nlohmann::json::object();  // driver options, camera, limits

  // Floats of one decision row.
  int decision_width() const {
    return static_cast<int>(tap_layers.size()) * llm_width + tower_width;
  }
  nlohmann::json to_json() const;
  static CollectionMeta from_json(const nlohmann::json& j, const std::string& where);
};

struct CollectedEpisode {
  int64_t episode_id = 0;
  std::string scene_id;
  uint64_t offset = 0;  // float index of its instruction row in the features file
  std::vector<int> decision_steps;
  std::vector<double> distances;           // geodesic distance to the goal at each decision
  std::vector<uint8_t> visible;            // the camera-height visibility test at each decision
  std::vector<eval::Point3> positions;     // start, then after every action
  std::vector<double> position_distances;  // geodesic distance at each position
  std::vector<int> collision_steps;        // steps whose action collided
  std::vector<eval::Point3> gt_locations;  // nDTW's reference
  double geodesic_distance = 0;            // D0, for SPL
  double success_distance = 3.0;
  eval::EpisodeResult result;  // the episode as it ran (no stop head)

  size_t decisions() const { return decision_steps.size(); }
};

// Appends episodes to one shard of a collection directory. Opening checks the directory's
// record of the run (a resumed run must use the same arguments), cuts a torn tail off both
// files and refuses files that disagree with each other.
class CollectionWriter {
 public:
  CollectionWriter(const std::string& dir, const std::string& suffix, const CollectionMeta& meta);
  const std::set<int64_t>& done() const { return done_; }
  const std::vector<CollectedEpisode>& episodes() const { return episodes_; }
  // `rows`: the instruction row, then one decision row per decision.
  void append(CollectedEpisode episode, const std::vector<float>& rows);

 private:
  CollectionMeta meta_;
  std::string episodes_path_, features_path_;
  uint64_t features_floats_ = 0;
  std::set<int64_t> done_;
  std::vector<CollectedEpisode> episodes_;
};

// Every shard of one or more collection directories, the features memory-mapped. All shards
// must come from the same backbone and taps; an episode id may appear once per source. Shards of
// both sources make meta().source "mixed" (training may join them; a replay needs "own").
class Collection {
 public:
  explicit Collection(const std::vector<std::string>& dirs);
  ~Collection();
  Collection(const Collection&) = delete;
  Collection& operator=(const Collection&) = delete;

  const CollectionMeta& meta() const { return meta_; }
  const std::vector<CollectedEpisode>& episodes() const { return episodes_; }
  const std::string& where() const { return where_; }
  const float* instruction(size_t episode) const;
  const float* decision(size_t episode, size_t k) const;
  // The column of tap layer `layer` in a decision row; throws naming the collection when the
  // collection did not tap it.
  int hidden_offset(int layer) const;
  int vision_offset() const { return static_cast<int>(meta_.tap_layers.size()) * meta_.llm_width; }

 private:
  struct Mapping;
  CollectionMeta meta_;
  std::string where_;
  std::vector<CollectedEpisode> episodes_;
  std::vector<size_t> shard_of_;  // per episode
  std::vector<std::unique_ptr<Mapping>> maps_;
};

// goal_rank_camera_height of each of an episode's decisions (docs/stop-heads.md, "The label").
std::vector<float> episode_targets(const CollectedEpisode& episode);

// The shard file names in a collection directory: the suffixes "" or "-shard-i-of-N" found.
std::vector<std::string> collection_shards(const std::string& dir);
CollectedEpisode episode_from_json(const nlohmann::json& j, const std::string& where);
nlohmann::json episode_to_json(const CollectedEpisode& e);

}  // namespace edgevln::stop
