// Turns a recorded episode into training sequences: one per window, the tokens and image rows
// the driver puts in the LLM context for that window (its own prompt code, memory schedule and
// voxel pruning), with the expert's action as the label before every answer token it covers,
// and the labels that differ from the window's previous action marked as keyframes. Also
// single frames shaped as one later turn, for auxiliary tasks (frame_turn).
#pragma once

#include <edgevln/edgevln.h>

#include <string>
#include <vector>

#include "driver/answer-decoder.h"
#include "train/rollout-recorder.h"
#include "train/training-sequence.h"

namespace edgevln::train {

class WindowSequenceBuilder {
 public:
  // `options` are the driver's (window, memory, pruning, chunk grammar); the decoding is
  // constrained, as the trained model is run. `features_layer` >= 0: the sequences also say
  // where each image row comes from (TrainingSequence::frames, image_sources), for a trainer
  // of the projector and the last tower layers; the recorded episodes must then hold their
  // frames' hidden state entering that tower layer (RolloutRecorder's features_layer).
  WindowSequenceBuilder(const LanguageModel& llm, const DriverOptions& options,
                        int tokens_per_frame, int features_layer = -1);
  // A layer, not a flag: `true` would name layer 1.
  WindowSequenceBuilder(const LanguageModel&, const DriverOptions&, int, bool) = delete;

  std::vector<TrainingSequence> build(const RecordedEpisode& episode) const;
  // One frame alone, a sequence of its own shaped as a later turn (the turn's text, the frame's
  // rows, the answer header; no system prompt, instruction or earlier turns), labelled with
  // `action`: for auxiliary tasks on single frames.
  // `features`: the frame's hidden state entering features_layer(), required when the builder
  // keeps tower features.
  TrainingSequence frame_turn(std::vector<float> embedding, Action action,
                              std::shared_ptr<const std::vector<float>> features = nullptr) const;
  // The token ids the answer grammar allows: the losses are taken over these only.
  std::vector<int32_t> candidate_tokens() const;
  int32_t action_token(Action action) const;
  const DriverOptions& options() const { return options_; }
  bool tower_features() const { return features_layer_ >= 0; }
  int features_layer() const { return features_layer_; }

 private:
  void append_segments(TrainingSequence& seq, const std::vector<Segment>& segments) const;

  const LanguageModel& llm_;
  DriverOptions options_;
  driver::AnswerDecoder decoder_;
  int tokens_per_frame_;
  int grid_;
  int features_layer_;
};

}  // namespace edgevln::train
