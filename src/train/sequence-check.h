// Validation of a TrainingSequence against the model it is fed to, so that a bad sequence is
// one error naming it and the field instead of a ggml assertion.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "model/backbone-format.h"
#include "train/training-sequence.h"

namespace edgevln::train {

// `where` names the sequence ("training sequence 3"); `candidates` empty = whole vocabulary.
void check_sequence(const TrainingSequence& sequence, const model::LlmConfig& config,
                    const std::vector<int32_t>& candidates, const std::string& where);

// The sources of a sequence's image rows (TrainingSequence::frames, image_sources) for a
// projector whose frames hold `features_per_frame` floats, entering tower layer `frames_layer`,
// and pool to `tokens_per_frame` rows.
void check_image_sources(const TrainingSequence& sequence, size_t features_per_frame,
                         int tokens_per_frame, int frames_layer, const std::string& where);

// Index of `token` in `candidates`, or the token itself when the list is empty.
int target_column(int32_t token, const std::vector<int32_t>& candidates);

}  // namespace edgevln::train
