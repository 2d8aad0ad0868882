#include "eval/shard.h"

#include <algorithm>
#include <cstdlib>
#include <map>

#include "edgevln/edgevln.h"

namespace edgevln::eval {
namespace {

// A whole non-negative decimal number, or -1.
long long whole_number(const std::string& text) {
  if (text.empty() || text.size() > 9 ||
      !std::all_of(text.begin(), text.end(), [](char c) { return c >= '0' && c <= '9'; }))
    return -1;
  return std::stoll(text);
}

long long environment_number(const EnvironmentLookup& environment, const char* name) {
  const char* value = environment(name);
  if (!value) return -1;
  const long long n = whole_number(value);
  if (n < 0)
    throw Error(std::string("--shard auto: ") + name + " is \"" + value +
                "\", expected a whole number");
  return n;
}

}  // namespace

const char* process_environment(const char* name) {
  return std::getenv(name);
}

void parse_shard(const std::string& text, int* index, int* count,
                 const EnvironmentLookup& environment) {
  const size_t slash = text.find('/');
  const std::string head = text.substr(0, slash);
  const std::string tail = slash == std::string::npos ? "" : text.substr(slash + 1);
  long long i = -1, n = -1;
  if (head == "auto") {
    if (slash != std::string::npos) {
      n = whole_number(tail);
      if (n < 1) throw Error("--shard: expected auto/N with N >= 1, got \"" + text + "\"");
    }
    const char* from = nullptr;
    if ((i = environment_number(environment, "SLURM_ARRAY_TASK_ID")) >= 0) {
      from = "SLURM_ARRAY_TASK_ID";
      if (n < 0) n = environment_number(environment, "SLURM_ARRAY_TASK_COUNT");
    } else if ((i = environment_number(environment, "SLURM_PROCID")) >= 0) {
      from = "SLURM_PROCID";
      if (n < 0) n = environment_number(environment, "SLURM_NTASKS");
    } else {
      throw Error("--shard " + text +
                  ": no Slurm task in the environment (neither SLURM_ARRAY_TASK_ID nor "
                  "SLURM_PROCID is set); outside Slurm give --shard i/N");
    }
    if (n < 1)
      throw Error("--shard " + text + ": " + from +
                  " is set but the task count is not; give --shard auto/N");
    if (i >= n)
      throw Error("--shard " + text + ": " + from + " is " + std::to_string(i) +
                  ", expected below the shard count " + std::to_string(n) +
                  " (number array tasks from 0)");
  } else {
    if (slash != std::string::npos) {
      i = whole_number(head);
      n = whole_number(tail);
    }
    if (i < 0 || n < 1 || i >= n)
      throw Error("--shard: expected i/N with 0 <= i < N, auto or auto/N, got \"" + text + "\"");
  }
  *index = static_cast<int>(i);
  *count = static_cast<int>(n);
}

ShardBy parse_shard_by(const std::string& text) {
  if (text == "episode") return ShardBy::episode;
  if (text == "scene") return ShardBy::scene;
  throw Error("--shard-by: expected episode | scene, got \"" + text + "\"");
}

const char* shard_by_name(ShardBy by) {
  return by == ShardBy::scene ? "scene" : "episode";
}

std::vector<size_t> shard_positions(const std::vector<std::string>& scene_ids, int index, int count,
                                    ShardBy by, int limit) {
  if (count < 1 || index < 0 || index >= count)
    throw Error("--shard: expected 0 <= i < N, got " + std::to_string(index) + "/" +
                std::to_string(count));
  std::vector<size_t> out;
  if (by == ShardBy::episode) {
    for (size_t k = static_cast<size_t>(index); k < scene_ids.size();
         k += static_cast<size_t>(count))
      out.push_back(k);
  } else {
    struct Scene {
      size_t first = 0, episodes = 0;
      int shard = 0;
    };
    std::map<std::string, Scene> scenes;
    for (size_t k = 0; k < scene_ids.size(); ++k) {
      auto [it, added] = scenes.try_emplace(scene_ids[k]);
      if (added) it->second.first = k;
      ++it->second.episodes;
    }
    std::vector<Scene*> order;
    for (auto& [id, scene] : scenes) order.push_back(&scene);
    std::sort(order.begin(), order.end(), [](const Scene* a, const Scene* b) {
      return a->episodes != b->episodes ? a->episodes > b->episodes : a->first < b->first;
    });
    std::vector<size_t> load(static_cast<size_t>(count), 0);
    for (Scene* scene : order) {
      const size_t lightest =
          static_cast<size_t>(std::min_element(load.begin(), load.end()) - load.begin());
      scene->shard = static_cast<int>(lightest);
      load[lightest] += scene->episodes;
    }
    for (size_t k = 0; k < scene_ids.size(); ++k)
      if (scenes[scene_ids[k]].shard == index) out.push_back(k);
  }
  if (limit > 0 && out.size() > static_cast<size_t>(limit)) out.resize(static_cast<size_t>(limit));
  return out;
}

std::string shard_suffix(int index, int count) {
  if (count == 1) return "";
  return "-shard-" + std::to_string(index) + "-of-" + std::to_string(count);
}

}  // namespace edgevln::eval
