// --shard and --shard-by, as `eval` and `stop-head collect` take them (eval/shard.h).
#pragma once

#include <CLI/CLI.hpp>

#include <string>

#include "eval/evaluator.h"

namespace edgevln::cli {

struct ShardArgs {
  std::string shard = "0/1";
  std::string by = "episode";
};

void add_shard_options(CLI::App* cmd, ShardArgs& args);
// Parses the flags into the run's options (reading Slurm's environment for `auto`).
void apply_shard_options(const ShardArgs& args, eval::EvalOptions* options);

}  // namespace edgevln::cli
