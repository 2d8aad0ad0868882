#include "train/sequence-check.h"

#include <edgevln/edgevln.h>

#include <algorithm>

namespace edgevln::train {

int target_column(int32_t token, const std::vector<int32_t>& candidates) {
  if (candidates.empty()) return token;
  const auto it = std::find(candidates.begin(), candidates.end(), token);
  return it == candidates.end() ? -1 : static_cast<int>(it - candidates.begin());
}

void check_sequence(const TrainingSequence& s, const model::LlmConfig& config,
                    const std::vector<int32_t>& candidates, const std::string& where) {
  const auto n_vocab = static_cast<int64_t>(config.n_vocab);
  if (s.tokens.empty()) throw Error(where + ": no positions (tokens is empty)");
  size_t image_positions = 0;
  for (size_t i = 0; i < s.tokens.size(); ++i) {
    const int32_t t = s.tokens[i];
    if (t == -1) {
      ++image_positions;
    } else if (t < 0 || t >= n_vocab) {
      throw Error(where + ": tokens[" + std::to_string(i) + "] is " + std::to_string(t) +
                  ", expected -1 (image row) or a token id in 0.." + std::to_string(n_vocab - 1));
    }
  }
  if (s.image_rows.size() != image_positions * config.n_embd)
    throw Error(where + ": image_rows holds " + std::to_string(s.image_rows.size()) +
                " floats, expected " + std::to_string(image_positions) + " image positions x " +
                std::to_string(config.n_embd) + " (embedding_length)");
  if (s.label_positions.empty()) throw Error(where + ": no label positions");
  if (s.labels.size() != s.label_positions.size())
    throw Error(where + ": " + std::to_string(s.labels.size()) + " labels for " +
                std::to_string(s.label_positions.size()) + " label positions, expected as many");
  for (size_t i = 0; i < s.label_positions.size(); ++i) {
    const int p = s.label_positions[i];
    if (p < 0 || p >= static_cast<int>(s.tokens.size()))
      throw Error(where + ": label_positions[" + std::to_string(i) + "] is " + std::to_string(p) +
                  ", expected 0.." + std::to_string(s.tokens.size() - 1) + " (the positions)");
    if (i > 0 && p <= s.label_positions[i - 1])
      throw Error(where + ": label_positions[" + std::to_string(i) + "] is " + std::to_string(p) +
                  ", expected increasing positions");
    const int32_t label = s.labels[i];
    if (label < 0 || label >= n_vocab || target_column(label, candidates) < 0)
      throw Error(where + ": labels[" + std::to_string(i) + "] is token " + std::to_string(label) +
                  ", expected " +
                  (candidates.empty() ? "a token id below " + std::to_string(n_vocab)
                                      : std::string("one of the candidate tokens")));
  }
  if (!s.keyframes.empty() && s.keyframes.size() != s.labels.size())
    throw Error(where + ": " + std::to_string(s.keyframes.size()) + " keyframe marks for " +
                std::to_string(s.labels.size()) + " labels, expected as many or none");
  for (size_t i = 0; i < s.keyframes.size(); ++i)
    if (s.keyframes[i] > 1)
      throw Error(where + ": keyframes[" + std::to_string(i) + "] is " +
                  std::to_string(s.keyframes[i]) + ", expected 0 or 1");
}

void check_image_sources(const TrainingSequence& s, size_t features_per_frame, int tokens_per_frame,
                         int frames_layer, const std::string& where) {
  const auto image_positions =
      static_cast<size_t>(std::count(s.tokens.begin(), s.tokens.end(), -1));
  if (s.image_sources.size() != image_positions)
    throw Error(where + ": " + std::to_string(s.image_sources.size()) + " image row sources for " +
                std::to_string(image_positions) +
                " image positions, expected one per image position (the projector is trained, "
                "so the rows are computed from the frames' tower output)");
  if (!s.frames.empty() && s.frames_layer != frames_layer)
    throw Error(where + ": frames_layer " + std::to_string(s.frames_layer) + ", expected " +
                std::to_string(frames_layer) +
                " (the frames must hold the hidden state entering the first tower layer that "
                "trains: the feature layer less TrainerOptions::tower_layers)");
  for (size_t f = 0; f < s.frames.size(); ++f)
    if (!s.frames[f] || s.frames[f]->size() != features_per_frame)
      throw Error(where + ": frames[" + std::to_string(f) + "] holds " +
                  std::to_string(s.frames[f] ? s.frames[f]->size() : 0) + " floats, expected " +
                  std::to_string(features_per_frame) +
                  " (patches x tower width of the projector's vision file)");
  const int64_t rows = static_cast<int64_t>(s.frames.size()) * tokens_per_frame;
  for (size_t i = 0; i < s.image_sources.size(); ++i)
    if (s.image_sources[i] < 0 || s.image_sources[i] >= rows)
      throw Error(where + ": image_sources[" + std::to_string(i) + "] is " +
                  std::to_string(s.image_sources[i]) + ", expected 0.." + std::to_string(rows - 1) +
                  " (" + std::to_string(s.frames.size()) + " frames x " +
                  std::to_string(tokens_per_frame) + " tokens)");
}

}  // namespace edgevln::train
