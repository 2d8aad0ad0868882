// A TrainingSequence as the segments LanguageModel::append takes: the same positions fed to
// llama.cpp, for checking a trained model on the data it was trained on.
#pragma once

#include <edgevln/edgevln.h>

#include <vector>

#include "train/training-sequence.h"

namespace edgevln::train {

// Runs of tokens become token segments, runs of image rows embedding segments (marked `tap`
// when asked, so their hidden states come back from the tap layer).
std::vector<Segment> to_segments(const TrainingSequence& sequence, int n_embd, bool tap_images);

}  // namespace edgevln::train
