// Baseline agents: the expert (shortest-path follower on the grid; SR close to 100 %),
// VLN-CE's random agent (STOP 0.02, FORWARD 0.68, LEFT 0.15, RIGHT 0.15, seeded per episode
// so results do not depend on order, sharding or resuming), and forward-only (FORWARD for a
// fixed number of steps, then STOP).
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "eval/agent.h"
#include "sim/shortest-path-follower.h"

namespace edgevln::eval {

std::unique_ptr<Agent> make_expert_agent(const sim::FollowerConfig& config = {});
std::unique_ptr<Agent> make_random_agent(uint64_t seed);
std::unique_ptr<Agent> make_forward_agent(int forward_steps = 40);
// "expert" (with `expert`'s settings), "random" (seeded) or "forward"; throws Error naming the
// accepted names otherwise.
std::unique_ptr<Agent> make_baseline_agent(const std::string& name, uint64_t seed = 0,
                                           const sim::FollowerConfig& expert = {});
bool is_baseline_agent(const std::string& name);

}  // namespace edgevln::eval
