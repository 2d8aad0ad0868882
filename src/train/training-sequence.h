// One training example for the backbone: a whole StreamVLN window exactly as the driver feeds
// it to the LLM (prompt text, image rows, every turn and answer), or a single frame's turn of
// an auxiliary task, flattened to positions, with the answer tokens wanted at some of them.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

namespace edgevln::train {

struct TrainingSequence {
  // Per position: a token id, or -1 where the next row of `image_rows` goes in instead.
  std::vector<int32_t> tokens;
  std::vector<float> image_rows;  // (count of -1 in tokens) x n_embd, in position order
  // Where each image row comes from, for a trainer that trains the projector and perhaps the
  // last tower layers (the rows are then computed from these, with those as they stand): the
  // hidden state entering tower layer `frames_layer` of each frame the sequence shows (patches
  // x tower width, VisionEncoder::encode's tower_features; frames_layer = the feature layer for
  // the tower output), and per image row, in position order, frame index x tokens per frame +
  // its pooled token. Empty: the image rows are fixed.
  std::vector<std::shared_ptr<const std::vector<float>>> frames;
  int frames_layer = -1;
  std::vector<int32_t> image_sources;
  // The logit row of position label_positions[i] is trained towards labels[i] (the token the
  // expert wants next). Positions are increasing.
  std::vector<int> label_positions;
  std::vector<int32_t> labels;
  // Per label, 1 where it is a keyframe: an action label that repeating the window's previous
  // action would miss (or the window's first action, with none to repeat). Empty = none marked.
  // Behaviour cloning with action history learns to copy its own answers; keyframes are where
  // that fails and the instruction or the frames must decide (TrainerOptions::keyframe_weight).
  std::vector<uint8_t> keyframes;
};

}  // namespace edgevln::train
