// Single-frame turns labelled by what the frame itself shows: is the way ahead free, else which
// half is more open. A label no route decides, so a model trained on it must read the frame's
// image rows; `bench-frame-probe` scores what a tower and an LLM make of it, and
// `train-backbone --free-space-poses` adds them, each a sequence of its own, to the expert's
// windows (an auxiliary visual task).
#pragma once

#include <edgevln/edgevln.h>

#include <cstdint>
#include <vector>

#include "eval/episode.h"
#include "sim/camera.h"
#include "train/training-sequence.h"
#include "train/window-sequences.h"

namespace edgevln::train {

struct FreeSpaceOptions {
  int poses_per_episode = 16;  // seeded random free poses in each episode's house
  // FORWARD when no obstacle (a pixel of the central third of the lower half that is not the
  // floor) is nearer; else the turn towards the half of the frame with more depth. At 4:3 and
  // 79 degrees the camera sees the floor only beyond 2.0 m, so below that a wall fills the
  // lower half whatever its distance.
  double free_ahead_m = 2.5;
  uint64_t seed = 0;
};

// Throws Error when `depth` is not an image of `camera`'s size.
Action free_space_action(const DepthImage& depth, const sim::CameraConfig& camera,
                         double free_ahead_m);

// For every episode, `poses_per_episode` frames of its house, each a sequence shaped as one
// later turn (WindowSequenceBuilder::frame_turn) labelled with its free-space action. `progress`
// prints a count to stderr.
std::vector<TrainingSequence> free_space_sequences(const std::vector<eval::Episode>& episodes,
                                                   VisionEncoder& vision,
                                                   const WindowSequenceBuilder& builder,
                                                   const sim::CameraConfig& camera,
                                                   const FreeSpaceOptions& options, bool progress);

}  // namespace edgevln::train
