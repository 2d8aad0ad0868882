// The inputs of a stop head as inference and training both prepare them, with one piece of
// code each: standardisation by the training data's statistics, LATTE's causal moving
// average, and the instruction's embedding.
#pragma once

#include <edgevln/edgevln.h>

#include <string>
#include <vector>

namespace edgevln::stop {

// out[i] = (x[i] - mean[i]) * scale[i]; out may alias x.
void normalise(const float* x, const float* mean, const float* scale, int n, float* out);
// The mean of `count` rows of `dim` floats, summed oldest first.
void mean_of_rows(const float* const* rows, int count, int dim, float* out);
// The mean of the LLM's token embeddings of the instruction text (tokenized alone).
std::vector<float> instruction_embedding(const LanguageModel& llm, const std::string& instruction);

}  // namespace edgevln::stop
