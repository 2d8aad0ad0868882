// Which episodes of an episodes file one process of a split evaluation takes (`--shard`,
// `--shard-by`), shared by `eval`, `stop-head collect` and the Habitat bridge's client.
//
// `--shard i/N` names the shard; `auto` reads it from Slurm's environment (an array task:
// SLURM_ARRAY_TASK_ID of SLURM_ARRAY_TASK_COUNT; a task of `srun`: SLURM_PROCID of
// SLURM_NTASKS), and `auto/N` takes only the index from there, so that a task resubmitted on
// its own (`sbatch --array=2`) still knows it is one of N.
//
// By episode, shard i holds the positions k with k mod N == i. By scene, every scene's
// episodes go to one shard: scenes by episode count (most first, ties in order of first
// appearance), each to the shard with the fewest episodes so far (ties: the lowest index), so
// a task loads few houses and the shards stay close in size. Either way a shard keeps its
// episodes in file order, and --limit then keeps its first N.
#pragma once

#include <cstddef>
#include <functional>
#include <string>
#include <vector>

namespace edgevln::eval {

enum class ShardBy { episode, scene };

// Reads one environment variable (nullptr: unset); the process environment by default.
using EnvironmentLookup = std::function<const char*(const char*)>;
const char* process_environment(const char* name);

// "i/N", "auto" or "auto/N" -> (i, N) with 0 <= i < N; throws Error naming what was found.
void parse_shard(const std::string& text, int* index, int* count,
                 const EnvironmentLookup& environment = process_environment);
// "episode" | "scene"; throws Error otherwise.
ShardBy parse_shard_by(const std::string& text);
const char* shard_by_name(ShardBy by);

// Positions in the episodes file of a shard, limited (limit 0: all). scene_ids: the file's
// episodes' scenes, in file order.
std::vector<size_t> shard_positions(const std::vector<std::string>& scene_ids, int index, int count,
                                    ShardBy by, int limit);

// "" for one shard, else "-shard-i-of-N" (the suffix of a shard's file names).
std::string shard_suffix(int index, int count);

}  // namespace edgevln::eval
