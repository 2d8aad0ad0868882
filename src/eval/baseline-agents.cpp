#include "eval/baseline-agents.h"

#include <optional>

#include "sim/environment.h"
#include "sim/random.h"
#include "sim/shortest-path-follower.h"

namespace edgevln::eval {
namespace {

class ExpertAgent : public Agent {
 public:
  explicit ExpertAgent(const sim::FollowerConfig& config) : config_(config) {
    // Before any episode starts, rather than at the first one's follower.
    sim::check_tolerance_turns(config.tolerance_turns, "FollowerConfig::tolerance_turns");
  }
  void reset(const EpisodeContext& ctx) override {
    env_ = &ctx.environment;
    follower_.emplace(env_->goal_field(), config_);
  }
  Action act(const Observation&) override { return follower_->next_action(env_->state()); }
  bool needs_observation() const override { return false; }

 private:
  sim::FollowerConfig config_;
  const sim::Environment* env_ = nullptr;
  std::optional<sim::ShortestPathFollower> follower_;
};

class RandomAgent : public Agent {
 public:
  explicit RandomAgent(uint64_t seed) : seed_(seed), rng_(seed) {}
  void reset(const EpisodeContext& ctx) override {
    rng_ = sim::Rng(sim::derive_seed(seed_, static_cast<uint64_t>(ctx.episode.episode_id)));
  }
  Action act(const Observation&) override {
    const double u = rng_.uniform();
    if (u < 0.02) return Action::Stop;
    if (u < 0.70) return Action::Forward;
    if (u < 0.85) return Action::TurnLeft;
    return Action::TurnRight;
  }
  bool needs_observation() const override { return false; }

 private:
  uint64_t seed_;
  sim::Rng rng_;
};

class ForwardAgent : public Agent {
 public:
  explicit ForwardAgent(int steps) : steps_(steps) {}
  void reset(const EpisodeContext&) override { taken_ = 0; }
  Action act(const Observation&) override {
    return taken_++ < steps_ ? Action::Forward : Action::Stop;
  }
  bool needs_observation() const override { return false; }

 private:
  int steps_;
  int taken_ = 0;
};

}  // namespace

std::unique_ptr<Agent> make_expert_agent(const sim::FollowerConfig& config) {
  return std::make_unique<ExpertAgent>(config);
}
std::unique_ptr<Agent> make_random_agent(uint64_t seed) {
  return std::make_unique<RandomAgent>(seed);
}
std::unique_ptr<Agent> make_forward_agent(int forward_steps) {
  return std::make_unique<ForwardAgent>(forward_steps);
}

bool is_baseline_agent(const std::string& name) {
  return name == "expert" || name == "random" || name == "forward";
}

std::unique_ptr<Agent> make_baseline_agent(const std::string& name, uint64_t seed,
                                           const sim::FollowerConfig& expert) {
  if (name == "expert") return make_expert_agent(expert);
  if (name == "random") return make_random_agent(seed);
  if (name == "forward") return make_forward_agent();
  throw Error("--agent: expected a baseline agent (expert, random or forward), got \"" + name +
              "\"");
}

}  // namespace edgevln::eval
