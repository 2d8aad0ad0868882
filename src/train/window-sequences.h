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
  // constrained, as the trained model is run.
  WindowSequenceBuilder(const LanguageModel& llm, const DriverOptions& options,
                        int tokens_per_frame);

  std::vector<TrainingSequence> build(const RecordedEpisode& episode) const;
  // One frame alone, a sequence of its own shaped as a later turn (the turn's text, the frame's
  // rows, the answer header; no system prompt, instruction or earlier turns), labelled with
  // `action`: for auxiliary tasks on single frames.
  TrainingSequence frame_turn(std::vector<float> embedding, Action action) const;
  // The token ids the answer grammar allows: the losses are taken over these only.
  std::vector<int32_t> candidate_tokens() const;
  int32_t action_token(Action action) const;
  const DriverOptions& options() const { return options_; }

 private:
  void append_segments(TrainingSequence& seq, const std::vector<Segment>& segments) const;

  const LanguageModel& llm_;
  DriverOptions options_;
  driver::AnswerDecoder decoder_;
  int grid_;
};

}  // namespace edgevln::train
