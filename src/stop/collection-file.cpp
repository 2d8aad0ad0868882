#include "stop/collection-file.h"

#include <dirent.h>
#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <map>

#include "common/append-file.h"
#include "common/atomic-file.h"
#include "common/file-kind.h"
#include "eval/evaluator.h"
#include "stop/goal-label.h"

namespace edgevln::stop {

using nlohmann::json;

namespace {

constexpr int kFormatVersion = 1;

const json& member(const json& j, const char* key, const std::string& where) {
  if (!j.is_object()) throw Error(where + ": expected a JSON object");
  const auto it = j.find(key);
  if (it == j.end()) throw Error(where + ": missing field '" + key + "'");
  return *it;
}

std::string text(const json& j, const char* key, const std::string& where) {
  const json& v = member(j, key, where);
  if (!v.is_string())
    throw Error(where + ": field '" + key + "': found " + v.dump() + ", expected a string");
  return v.get<std::string>();
}

int64_t integer(const json& j, const char* key, const std::string& where) {
  const json& v = member(j, key, where);
  if (!v.is_number_integer())
    throw Error(where + ": field '" + key + "': found " + v.dump() + ", expected an integer");
  return v.get<int64_t>();
}

double finite(const json& v, const std::string& where, const std::string& field) {
  if (!v.is_number() || !std::isfinite(v.get<double>()))
    throw Error(where + ": field " + field + ": found " + v.dump() + ", expected a finite number");
  return v.get<double>();
}

const json& array(const json& j, const char* key, const std::string& where) {
  const json& v = member(j, key, where);
  if (!v.is_array()) throw Error(where + ": field '" + key + "': expected an array");
  return v;
}

std::vector<double> numbers(const json& j, const char* key, const std::string& where) {
  std::vector<double> out;
  const json& a = array(j, key, where);
  for (size_t i = 0; i < a.size(); ++i)
    out.push_back(finite(a[i], where, std::string(key) + "[" + std::to_string(i) + "]"));
  return out;
}

std::vector<eval::Point3> points(const json& j, const char* key, const std::string& where) {
  std::vector<eval::Point3> out;
  const json& a = array(j, key, where);
  for (size_t i = 0; i < a.size(); ++i) {
    const std::string field = std::string(key) + "[" + std::to_string(i) + "]";
    if (!a[i].is_array() || a[i].size() != 3)
      throw Error(where + ": field " + field + ": expected [x, y, z]");
    out.push_back({finite(a[i][0], where, field), finite(a[i][1], where, field),
                   finite(a[i][2], where, field)});
  }
  return out;
}

json points_json(const std::vector<eval::Point3>& ps) {
  json a = json::array();
  for (const auto& p : ps) a.push_back({p[0], p[1], p[2]});
  return a;
}

std::string meta_path(const std::string& dir, const std::string& suffix) {
  return dir + "/collection" + suffix + ".json";
}
std::string episodes_path(const std::string& dir, const std::string& suffix) {
  return dir + "/episodes" + suffix + ".jsonl";
}
std::string features_path(const std::string& dir, const std::string& suffix) {
  return dir + "/features" + suffix + ".f32";
}

uint64_t floats_of(const CollectionMeta& meta, const CollectedEpisode& e) {
  return static_cast<uint64_t>(meta.llm_width) +
         e.decisions() * static_cast<uint64_t>(meta.decision_width());
}

uint64_t size_or_zero(const std::string& path) {
  struct stat st;
  if (::stat(path.c_str(), &st) != 0) return 0;
  if (!S_ISREG(st.st_mode)) throw Error(path + ": not a regular file");
  return static_cast<uint64_t>(st.st_size);
}

std::vector<CollectedEpisode> read_episode_lines(const std::string& path, bool repair) {
  std::vector<CollectedEpisode> out;
  const auto lines = read_complete_lines(path, repair);
  for (size_t i = 0; i < lines.size(); ++i) {
    if (lines[i].empty()) continue;
    const std::string where = path + ":" + std::to_string(i + 1);
    json j;
    try {
      j = json::parse(lines[i]);
    } catch (const json::exception& e) {
      throw Error(where + ": not valid JSON (" + e.what() + ")");
    }
    out.push_back(episode_from_json(j, where));
  }
  return out;
}

// The features a shard's episodes index must fit in its file, episode after episode.
uint64_t indexed_floats(const CollectionMeta& meta, const std::vector<CollectedEpisode>& eps,
                        const std::string& where) {
  uint64_t end = 0;
  for (const auto& e : eps) {
    if (e.offset != end)
      throw Error(where + ": episode " + std::to_string(e.episode_id) + " starts at float " +
                  std::to_string(e.offset) + ", expected " + std::to_string(end) +
                  " (right after the previous episode)");
    end += floats_of(meta, e);
  }
  return end;
}

}  // namespace

json CollectionMeta::to_json() const {
  return {{"format_version", kFormatVersion},
          {"source", source},
          {"episodes", episodes},
          {"shard", shard},
          {"limit", limit},
          {"backbone",
           {{"llm", llm},
            {"llm_sha256", llm_sha256},
            {"vision", vision},
            {"vision_sha256", vision_sha256},
            {"llm_width", llm_width},
            {"llm_layers", llm_layers},
            {"tower_width", tower_width}}},
          {"tap_layers", tap_layers},
          {"run", run}};
}

CollectionMeta CollectionMeta::from_json(const json& j, const std::string& where) {
  if (integer(j, "format_version", where) != kFormatVersion)
    throw Error(where + ": field 'format_version': found " +
                member(j, "format_version", where).dump() + ", expected " +
                std::to_string(kFormatVersion));
  CollectionMeta m;
  m.source = text(j, "source", where);
  if (m.source != "own" && m.source != "expert")
    throw Error(where + ": field 'source': found '" + m.source + "', expected own | expert");
  m.episodes = text(j, "episodes", where);
  m.shard = text(j, "shard", where);
  m.limit = static_cast<int>(integer(j, "limit", where));
  const json& b = member(j, "backbone", where);
  m.llm = text(b, "llm", where);
  m.llm_sha256 = text(b, "llm_sha256", where);
  m.vision = text(b, "vision", where);
  m.vision_sha256 = text(b, "vision_sha256", where);
  // Bounded so that a decision row's floats (taps x llm_width + tower_width) fit an int: the
  // widths a stop head reads (head-config's limit), distinct taps of at most 4096 layers.
  const auto bounded = [&](const char* key, int64_t max) {
    const int64_t v = integer(b, key, where);
    if (v < 1 || v > max)
      throw Error(where + ": field 'backbone." + key + "': found " + std::to_string(v) +
                  ", expected 1.." + std::to_string(max));
    return static_cast<int>(v);
  };
  m.llm_width = bounded("llm_width", 1 << 16);
  m.llm_layers = bounded("llm_layers", 4096);
  m.tower_width = bounded("tower_width", 1 << 16);
  for (const json& t : array(j, "tap_layers", where)) {
    if (!t.is_number_integer() || t.get<int64_t>() < 1 || t.get<int64_t>() >= m.llm_layers ||
        std::find(m.tap_layers.begin(), m.tap_layers.end(), t.get<int>()) != m.tap_layers.end())
      throw Error(where + ": field 'tap_layers': found " + t.dump() +
                  ", expected distinct layers 1.." + std::to_string(m.llm_layers - 1));
    m.tap_layers.push_back(t.get<int>());
  }
  m.run = member(j, "run", where);
  return m;
}

json episode_to_json(const CollectedEpisode& e) {
  json visible = json::array();
  for (uint8_t v : e.visible) visible.push_back(v != 0);
  return {{"episode_id", e.episode_id},
          {"scene_id", e.scene_id},
          {"offset", e.offset},
          {"decision_steps", e.decision_steps},
          {"distances", e.distances},
          {"visible", visible},
          {"positions", points_json(e.positions)},
          {"position_distances", e.position_distances},
          {"collision_steps", e.collision_steps},
          {"gt_locations", points_json(e.gt_locations)},
          {"geodesic_distance", e.geodesic_distance},
          {"success_distance", e.success_distance},
          {"result", json::parse(eval::result_to_json_line(e.result))}};
}

CollectedEpisode episode_from_json(const json& j, const std::string& where) {
  CollectedEpisode e;
  e.episode_id = integer(j, "episode_id", where);
  e.scene_id = text(j, "scene_id", where);
  const json& offset = member(j, "offset", where);
  if (!offset.is_number_unsigned() && !(offset.is_number_integer() && offset.get<int64_t>() >= 0))
    throw Error(where + ": field 'offset': found " + offset.dump() + ", expected an integer >= 0");
  e.offset = offset.get<uint64_t>();
  for (const json& s : array(j, "decision_steps", where)) {
    if (!s.is_number_integer() || s.get<int64_t>() < 0 || s.get<int64_t>() > 100000 ||
        (!e.decision_steps.empty() && s.get<int>() <= e.decision_steps.back()))
      throw Error(where + ": field 'decision_steps': found " + s.dump() +
                  ", expected increasing step indices >= 0");
    e.decision_steps.push_back(s.get<int>());
  }
  e.distances = numbers(j, "distances", where);
  for (const json& v : array(j, "visible", where)) {
    if (!v.is_boolean()) throw Error(where + ": field 'visible': expected booleans");
    e.visible.push_back(v.get<bool>() ? 1 : 0);
  }
  e.positions = points(j, "positions", where);
  e.position_distances = numbers(j, "position_distances", where);
  for (const json& s : array(j, "collision_steps", where)) {
    if (!s.is_number_integer() || s.get<int64_t>() < 0 || s.get<int64_t>() > 100000)
      throw Error(where + ": field 'collision_steps': found " + s.dump() +
                  ", expected step indices");
    e.collision_steps.push_back(s.get<int>());
  }
  e.gt_locations = points(j, "gt_locations", where);
  e.geodesic_distance = finite(member(j, "geodesic_distance", where), where, "'geodesic_distance'");
  e.success_distance = finite(member(j, "success_distance", where), where, "'success_distance'");
  e.result = eval::result_from_json(member(j, "result", where).dump(), where + ": result");
  const size_t n = e.decisions();
  if (e.distances.size() != n || e.visible.size() != n)
    throw Error(where + ": " + std::to_string(n) + " decision steps but " +
                std::to_string(e.distances.size()) + " distances and " +
                std::to_string(e.visible.size()) + " visibility flags");
  if (e.positions.empty() || e.position_distances.size() != e.positions.size())
    throw Error(where + ": " + std::to_string(e.positions.size()) + " positions but " +
                std::to_string(e.position_distances.size()) + " position distances");
  if (n > 0 && static_cast<size_t>(e.decision_steps.back()) >= e.positions.size())
    throw Error(where + ": decision at step " + std::to_string(e.decision_steps.back()) +
                " beyond the trajectory's " + std::to_string(e.positions.size()) + " positions");
  for (double d : e.distances)
    if (d < 0)
      throw Error(where + ": field 'distances': found " + std::to_string(d) + ", expected >= 0");
  if (e.result.episode_id != e.episode_id)
    throw Error(where + ": result of episode " + std::to_string(e.result.episode_id) +
                ", expected " + std::to_string(e.episode_id));
  return e;
}

CollectionWriter::CollectionWriter(const std::string& dir, const std::string& suffix,
                                   const CollectionMeta& meta)
    : meta_(meta),
      episodes_path_(episodes_path(dir, suffix)),
      features_path_(features_path(dir, suffix)) {
  make_directories(dir);
  eval::check_or_write_run_file(meta_path(dir, suffix), meta.to_json());
  episodes_ = read_episode_lines(episodes_path_, /*repair=*/true);
  for (const auto& e : episodes_)
    if (!done_.insert(e.episode_id).second)
      throw Error(episodes_path_ + ": episode " + std::to_string(e.episode_id) + " appears twice");
  features_floats_ = indexed_floats(meta_, episodes_, episodes_path_);
  const uint64_t bytes = size_or_zero(features_path_);
  if (bytes < features_floats_ * sizeof(float))
    throw Error(features_path_ + ": holds " + std::to_string(bytes) + " bytes, but " +
                episodes_path_ + " indexes " + std::to_string(features_floats_ * sizeof(float)) +
                ": the features file was truncated or replaced; collect into a new --out");
  // Features of an episode whose index line never landed: cut, that episode runs again.
  if (bytes > features_floats_ * sizeof(float))
    truncate_file(features_path_, features_floats_ * sizeof(float));
}

void CollectionWriter::append(CollectedEpisode episode, const std::vector<float>& rows) {
  if (done_.count(episode.episode_id))
    throw Error(episodes_path_ + ": episode " + std::to_string(episode.episode_id) +
                " is already collected");
  if (rows.size() != floats_of(meta_, episode))
    throw Error(features_path_ + ": episode " + std::to_string(episode.episode_id) + ": " +
                std::to_string(rows.size()) + " floats for " + std::to_string(episode.decisions()) +
                " decisions, expected " + std::to_string(floats_of(meta_, episode)));
  for (size_t i = 0; i < rows.size(); ++i)
    if (!std::isfinite(rows[i]))
      throw Error(features_path_ + ": episode " + std::to_string(episode.episode_id) +
                  ": feature float " + std::to_string(i) + " is not finite");
  episode.offset = features_floats_;
  append_durably(features_path_, rows.data(), rows.size() * sizeof(float));
  const std::string line = episode_to_json(episode).dump() + "\n";
  append_durably(episodes_path_, line.data(), line.size());
  features_floats_ += rows.size();
  done_.insert(episode.episode_id);
  episodes_.push_back(std::move(episode));
}

std::vector<float> episode_targets(const CollectedEpisode& e) {
  const int closest = closest_approach_step(e.position_distances);
  std::vector<float> targets;
  for (size_t k = 0; k < e.decisions(); ++k)
    targets.push_back(goal_rank(e.distances[k], e.visible[k] != 0, e.decision_steps[k], closest));
  return targets;
}

std::vector<std::string> collection_shards(const std::string& dir) {
  std::vector<std::string> suffixes;
  DIR* d = ::opendir(dir.c_str());
  if (!d)
    throw Error(dir + ": cannot open the collection directory (" + std::strerror(errno) + ")");
  while (const dirent* entry = ::readdir(d)) {
    const std::string name = entry->d_name;
    if (name.size() >= 14 && name.compare(0, 8, "episodes") == 0 &&
        name.compare(name.size() - 6, 6, ".jsonl") == 0)
      suffixes.push_back(name.substr(8, name.size() - 14));
  }
  ::closedir(d);
  std::sort(suffixes.begin(), suffixes.end());
  if (suffixes.empty()) throw Error(dir + ": no episodes*.jsonl: not a stop-head collection");
  return suffixes;
}

struct Collection::Mapping {
  const float* data = nullptr;
  size_t bytes = 0;
  ~Mapping() {
    if (data) ::munmap(const_cast<float*>(data), bytes);
  }
};

Collection::Collection(const std::vector<std::string>& dirs) {
  if (dirs.empty()) throw Error("stop-head: expected at least one collection directory");
  std::set<std::pair<std::string, int64_t>> seen;  // (source, episode id)
  for (const std::string& dir : dirs) {
    where_ += (where_.empty() ? "" : ", ") + dir;
    for (const std::string& suffix : collection_shards(dir)) {
      const std::string mpath = meta_path(dir, suffix);
      json j;
      try {
        j = json::parse(read_file(mpath));
      } catch (const json::exception& e) {
        throw Error(mpath + ": not valid JSON (" + e.what() + ")");
      }
      const CollectionMeta m = CollectionMeta::from_json(j, mpath);
      if (maps_.empty()) {
        meta_ = m;
      } else {
        const auto differ = [&](const char* field, const std::string& a, const std::string& b) {
          if (a != b)
            throw Error(mpath + ": " + field + ": found " + a + ", expected " + b +
                        " as in the collection's first shard (one collection, one backbone)");
        };
        differ("backbone.llm_sha256", m.llm_sha256, meta_.llm_sha256);
        differ("backbone.vision_sha256", m.vision_sha256, meta_.vision_sha256);
        if (m.source != meta_.source) meta_.source = "mixed";  // training may join sources
        differ("tap_layers", json(m.tap_layers).dump(), json(meta_.tap_layers).dump());
        differ("backbone widths", std::to_string(m.llm_width) + "/" + std::to_string(m.tower_width),
               std::to_string(meta_.llm_width) + "/" + std::to_string(meta_.tower_width));
      }
      const std::string epath = episodes_path(dir, suffix);
      auto eps = read_episode_lines(epath, /*repair=*/false);
      const uint64_t floats = indexed_floats(m, eps, epath);
      const std::string fpath = features_path(dir, suffix);
      auto mapping = std::make_unique<Mapping>();
      if (floats > 0) {
        const uint64_t bytes = size_or_zero(fpath);
        if (bytes < floats * sizeof(float))
          throw Error(fpath + ": holds " + std::to_string(bytes) + " bytes, but " + epath +
                      " indexes " + std::to_string(floats * sizeof(float)) +
                      ": truncated or half-written features");
        require_regular_input(fpath);
        const int fd = ::open(fpath.c_str(), O_RDONLY);
        if (fd < 0) throw Error(fpath + ": cannot open (" + std::strerror(errno) + ")");
        void* p = ::mmap(nullptr, floats * sizeof(float), PROT_READ, MAP_PRIVATE, fd, 0);
        ::close(fd);
        if (p == MAP_FAILED) throw Error(fpath + ": cannot map (" + std::strerror(errno) + ")");
        mapping->data = static_cast<const float*>(p);
        mapping->bytes = floats * sizeof(float);
      }
      for (auto& e : eps) {
        if (!seen.insert({m.source, e.episode_id}).second)
          throw Error(epath + ": episode " + std::to_string(e.episode_id) +
                      " also appears in another shard of the same source");
        shard_of_.push_back(maps_.size());
        episodes_.push_back(std::move(e));
      }
      maps_.push_back(std::move(mapping));
    }
  }
}

Collection::~Collection() = default;

const float* Collection::instruction(size_t episode) const {
  const CollectedEpisode& e = episodes_.at(episode);
  return maps_[shard_of_[episode]]->data + e.offset;
}

const float* Collection::decision(size_t episode, size_t k) const {
  return instruction(episode) + meta_.llm_width + k * static_cast<size_t>(meta_.decision_width());
}

int Collection::hidden_offset(int layer) const {
  const auto it = std::find(meta_.tap_layers.begin(), meta_.tap_layers.end(), layer);
  if (it == meta_.tap_layers.end())
    throw Error(where_ + ": no features of layer " + std::to_string(layer) +
                " (collected: " + json(meta_.tap_layers).dump() +
                "); collect again with --tap-layer " + std::to_string(layer));
  return static_cast<int>(it - meta_.tap_layers.begin()) * meta_.llm_width;
}

}  // namespace edgevln::stop
