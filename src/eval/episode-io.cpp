#include "eval/episode-io.h"

#include <algorithm>
#include <cctype>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <unordered_map>

#include "edgevln/edgevln.h"
#include "eval/gzip-file.h"

namespace edgevln::eval {
namespace {

using nlohmann::json;

const json& field(const json& obj, const char* name, const std::string& where) {
  if (!obj.is_object() || !obj.contains(name))
    throw Error(where + ": missing field \"" + name + "\"");
  return obj.at(name);
}

double number(const json& v, const std::string& where) {
  if (!v.is_number())
    throw Error(where + ": expected a number, found " + std::string(v.type_name()));
  return v.get<double>();
}

double non_negative(const json& v, const std::string& where) {
  const double x = number(v, where);
  if (x < 0) throw Error(where + ": expected a value >= 0, found " + v.dump());
  return x;
}

// A token id, action or step count: converting a number beyond int's range is undefined.
int int_value(const json& v, const std::string& where) {
  const double x = number(v, where);
  if (!(x >= std::numeric_limits<int>::min() && x <= std::numeric_limits<int>::max()))
    throw Error(where + ": expected an integer, found " + v.dump());
  return static_cast<int>(x);
}

int64_t id_value(const json& v, const std::string& where) {
  if (v.is_number_integer()) return v.get<int64_t>();
  if (v.is_string()) {
    const std::string s = v.get<std::string>();
    if (!s.empty() && std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; }))
      return std::stoll(s);
  }
  throw Error(where + ": expected an integer id, found " + v.dump());
}

template <size_t N>
std::array<double, N> vec(const json& v, const std::string& where) {
  if (!v.is_array() || v.size() != N)
    throw Error(where + ": expected an array of " + std::to_string(N) + " numbers, found " +
                v.dump().substr(0, 80));
  std::array<double, N> out{};
  for (size_t k = 0; k < N; ++k) out[k] = number(v[k], where);
  return out;
}

json point_json(const Point3& p) {
  return json::array({p[0], p[1], p[2]});
}

json parse(const std::string& path) {
  const std::string text = read_maybe_gzip(path);
  try {
    return json::parse(text);
  } catch (const json::exception& e) {
    throw Error(path + ": not valid JSON (" + e.what() + ")");
  }
}

}  // namespace

std::vector<std::string> tokenize(const std::string& text) {
  std::vector<std::string> out;
  std::string cur;
  for (char ch : text) {
    const unsigned char c = static_cast<unsigned char>(ch);
    if (std::isalnum(c) || c == '\'') {
      cur += static_cast<char>(std::tolower(c));
    } else if (!cur.empty()) {
      out.push_back(cur);
      cur.clear();
    }
  }
  if (!cur.empty()) out.push_back(cur);
  return out;
}

std::vector<std::string> build_vocab(const std::vector<std::string>& texts) {
  std::set<std::string> words;
  for (const auto& t : texts)
    for (const auto& w : tokenize(t)) words.insert(w);
  std::vector<std::string> vocab = {"<PAD>", "<UNK>"};
  vocab.insert(vocab.end(), words.begin(), words.end());
  return vocab;
}

std::vector<int> encode_tokens(const std::string& text, const std::vector<std::string>& vocab,
                               size_t pad_to) {
  std::unordered_map<std::string, int> index;
  for (size_t k = 0; k < vocab.size(); ++k) index.emplace(vocab[k], static_cast<int>(k));
  std::vector<int> ids;
  for (const auto& w : tokenize(text)) {
    const auto it = index.find(w);
    ids.push_back(it == index.end() ? 1 : it->second);
  }
  if (ids.size() < pad_to) ids.resize(pad_to, 0);
  return ids;
}

EpisodeSet read_episodes(const std::string& path) {
  const json root = parse(path);
  EpisodeSet set;
  const json& eps = field(root, "episodes", path);
  if (!eps.is_array()) throw Error(path + ": \"episodes\" must be an array");
  set.episodes.reserve(eps.size());
  std::map<int64_t, size_t> first_with_id;  // an id names one episode: results are keyed by it
  for (size_t k = 0; k < eps.size(); ++k) {
    const json& e = eps[k];
    const std::string where = path + ": episodes[" + std::to_string(k) + "]";
    Episode ep;
    ep.episode_id = id_value(field(e, "episode_id", where), where + ".episode_id");
    const auto [seen, fresh] = first_with_id.emplace(ep.episode_id, k);
    if (!fresh)
      throw Error(where + ".episode_id: " + std::to_string(ep.episode_id) + " is also episodes[" +
                  std::to_string(seen->second) + "]'s; expected each id once");
    ep.trajectory_id = e.contains("trajectory_id")
                           ? id_value(e["trajectory_id"], where + ".trajectory_id")
                           : ep.episode_id;
    const json& scene = field(e, "scene_id", where);
    if (!scene.is_string()) throw Error(where + ".scene_id: expected a string");
    ep.scene_id = scene.get<std::string>();
    ep.start_position = vec<3>(field(e, "start_position", where), where + ".start_position");
    ep.start_rotation = vec<4>(field(e, "start_rotation", where), where + ".start_rotation");
    if (ep.start_rotation[0] == 0 && ep.start_rotation[1] == 0 && ep.start_rotation[2] == 0 &&
        ep.start_rotation[3] == 0)
      throw Error(where + ".start_rotation: found [0, 0, 0, 0], expected a non-zero quaternion "
                  "[x, y, z, w]");
    const json& goals = field(e, "goals", where);
    if (!goals.is_array() || goals.empty())
      throw Error(where + ".goals: expected a non-empty array");
    ep.goal_position =
        vec<3>(field(goals[0], "position", where + ".goals[0]"), where + ".goals[0].position");
    if (goals[0].contains("radius") && !goals[0]["radius"].is_null())
      ep.goal_radius = non_negative(goals[0]["radius"], where + ".goals[0].radius");
    const json& ins = field(e, "instruction", where);
    const json& text = field(ins, "instruction_text", where + ".instruction");
    if (!text.is_string() || text.get<std::string>().empty())
      throw Error(where + ".instruction.instruction_text: expected a non-empty string, found " +
                  text.dump().substr(0, 40));
    ep.instruction_text = text.get<std::string>();
    if (ins.contains("instruction_tokens") && ins["instruction_tokens"].is_array())
      for (const json& t : ins["instruction_tokens"])
        ep.instruction_tokens.push_back(int_value(t, where + ".instruction_tokens"));
    if (e.contains("reference_path") && !e["reference_path"].is_null()) {
      const json& path_points = e["reference_path"];
      if (!path_points.is_array() || path_points.empty())
        throw Error(where + ".reference_path: expected a non-empty array of points, found " +
                    path_points.dump().substr(0, 80));
      for (const json& p : path_points)
        ep.reference_path.push_back(vec<3>(p, where + ".reference_path"));
    }
    if (e.contains("info") && e["info"].is_object() && e["info"].contains("geodesic_distance"))
      ep.geodesic_distance =
          non_negative(e["info"]["geodesic_distance"], where + ".info.geodesic_distance");
    else
      throw Error(where + ": missing field \"info.geodesic_distance\" (needed for SPL)");
    set.episodes.push_back(std::move(ep));
  }
  if (root.contains("instruction_vocab") && root["instruction_vocab"].is_object()) {
    const json& v = root["instruction_vocab"];
    const json* words =
        v.contains("word_list") ? &v["word_list"] : (v.contains("itos") ? &v["itos"] : nullptr);
    if (words && words->is_array())
      for (const json& w : *words)
        if (w.is_string()) set.vocab.push_back(w.get<std::string>());
  }
  return set;
}

void write_episodes(const std::string& path, const EpisodeSet& set) {
  json eps = json::array();
  for (const Episode& ep : set.episodes) {
    json path_json = json::array();
    for (const auto& p : ep.reference_path) path_json.push_back(point_json(p));
    eps.push_back({{"episode_id", ep.episode_id},
                   {"trajectory_id", ep.trajectory_id},
                   {"scene_id", ep.scene_id},
                   {"start_position", point_json(ep.start_position)},
                   {"start_rotation", json::array({ep.start_rotation[0], ep.start_rotation[1],
                                                   ep.start_rotation[2], ep.start_rotation[3]})},
                   {"info", {{"geodesic_distance", ep.geodesic_distance}}},
                   {"goals", json::array({{{"position", point_json(ep.goal_position)},
                                           {"radius", ep.goal_radius}}})},
                   {"instruction",
                    {{"instruction_text", ep.instruction_text},
                     {"instruction_tokens", ep.instruction_tokens}}},
                   {"reference_path", path_json}});
  }
  json word2idx = json::object();
  for (size_t k = 0; k < set.vocab.size(); ++k) word2idx[set.vocab[k]] = k;
  json vocab = {{"word_list", set.vocab}, {"word2idx_dict", word2idx},     {"itos", set.vocab},
                {"stoi", word2idx},       {"num_vocab", set.vocab.size()}, {"UNK_INDEX", 1},
                {"PAD_INDEX", 0}};
  const json root = {{"episodes", eps}, {"instruction_vocab", vocab}};
  write_maybe_gzip(path, root.dump());
}

GroundTruthMap read_ground_truth(const std::string& path) {
  const json root = parse(path);
  if (!root.is_object()) throw Error(path + ": expected an object keyed by episode id");
  GroundTruthMap out;
  for (auto it = root.begin(); it != root.end(); ++it) {
    const std::string where = path + ": [\"" + it.key() + "\"]";
    const int64_t id = id_value(json(it.key()), where);
    GroundTruth gt;
    const json& v = it.value();
    if (v.contains("actions") && v["actions"].is_array())
      for (const json& a : v["actions"])
        gt.actions.push_back(int_value(a, where + ".actions"));
    if (v.contains("forward_steps"))
      gt.forward_steps = int_value(v["forward_steps"], where + ".forward_steps");
    const json& locs = field(v, "locations", where);
    if (!locs.is_array() || locs.empty())
      throw Error(where + ".locations: expected a non-empty array of points");
    for (const json& p : locs) gt.locations.push_back(vec<3>(p, where + ".locations"));
    out.emplace(id, std::move(gt));
  }
  return out;
}

void write_ground_truth(const std::string& path, const GroundTruthMap& gt) {
  json root = json::object();
  for (const auto& kv : gt) {
    json locs = json::array();
    for (const auto& p : kv.second.locations) locs.push_back(point_json(p));
    root[std::to_string(kv.first)] = {{"actions", kv.second.actions},
                                      {"forward_steps", kv.second.forward_steps},
                                      {"locations", locs}};
  }
  write_maybe_gzip(path, root.dump());
}

std::string ground_truth_path_for(const std::string& p) {
  for (const std::string suffix : {".json.gz", ".json"})
    if (p.size() > suffix.size() && p.compare(p.size() - suffix.size(), suffix.size(), suffix) == 0)
      return p.substr(0, p.size() - suffix.size()) + "_gt" + suffix;
  return p + "_gt.json.gz";
}

}  // namespace edgevln::eval
