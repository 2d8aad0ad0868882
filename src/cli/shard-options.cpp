#include "cli/shard-options.h"

namespace edgevln::cli {

void add_shard_options(CLI::App* cmd, ShardArgs& args) {
  cmd->add_option("--shard", args.shard,
                  "i/N: this run is shard i of N; auto: i and N from Slurm's environment "
                  "(array task or srun task); auto/N: only i from there")
      ->capture_default_str();
  cmd->add_option("--shard-by", args.by,
                  "episode: shard i takes episodes k with k mod N == i | scene: each scene's "
                  "episodes in one shard, shards balanced by episode count")
      ->capture_default_str();
}

void apply_shard_options(const ShardArgs& args, eval::EvalOptions* options) {
  eval::parse_shard(args.shard, &options->shard_index, &options->shard_count);
  options->shard_by = eval::parse_shard_by(args.by);
}

}  // namespace edgevln::cli
