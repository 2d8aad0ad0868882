// The closed loop with a stop head, replayed exactly from a collection of the same backbone's
// own rollouts without one. The head only adds STOPs and, until it fires, the driver computes
// what it computes without a head (the same tokens, the same taps), so an episode run with
// the head is its collected run cut at the first decision the trigger fires at. Tuning the
// trigger over a grid and reporting a head on a split then cost one collection, not one
// closed-loop run per grid cell; `eval --stop-head` checks the equality on real runs.
#pragma once

#include <edgevln/edgevln.h>

#include <string>
#include <vector>

#include "eval/results.h"
#include "stop/collection-file.h"

namespace edgevln::stop {

// Throws when the head was trained on another backbone than the collection's (by the files'
// SHA-256): its ranks there would be meaningless.
void require_same_backbone(const StopHead& head, const Collection& collection);

// Every decision's rank, episode by episode, through the head's inference code. The
// collection must hold the backbone's own rollouts (source "own") of the head's backbone.
std::vector<std::vector<float>> rank_episodes(const StopHead& head, const Collection& collection);

// The first decision the trigger fires at, or -1.
int first_firing(const std::vector<float>& ranks, const StopTrigger& trigger);

// The episode as the driver with the head would have run it (metrics recomputed on the cut
// trajectory; collisions after the cut dropped), its agent named `agent`.
eval::EpisodeResult replay_episode(const CollectedEpisode& episode, int fired_decision,
                                   const std::string& agent);

struct TriggerScore {
  StopTrigger trigger;
  eval::EvalSummary summary;
  int fired = 0;                  // episodes the head ended
  int corrected = 0, broken = 0;  // successes gained and lost against no head
};

struct TriggerGrid {
  std::vector<float> thresholds = {0.4f, 0.5f, 0.6f, 0.7f};
  std::vector<float> margins = {0.1f, 0.15f, 0.2f, 0.25f};
  std::vector<int> min_steps = {0, 2, 4, 8};
};

std::vector<TriggerScore> score_triggers(const Collection& collection,
                                         const std::vector<std::vector<float>>& ranks,
                                         const TriggerGrid& grid);
// Highest SR, then SPL, then lower NE; the first in grid order among equals.
const TriggerScore& best_trigger(const std::vector<TriggerScore>& scores);

}  // namespace edgevln::stop
