#include "train/window-sequences.h"

#include <algorithm>

#include "driver/memory-schedule.h"
#include "driver/streamvln-prompt.h"
#include "prune/voxel-pruner.h"

namespace edgevln::train {
namespace {

void append_tokens(TrainingSequence& seq, const std::vector<int32_t>& tokens) {
  seq.tokens.insert(seq.tokens.end(), tokens.begin(), tokens.end());
}

void label_next(TrainingSequence& seq, int32_t token, bool keyframe) {
  seq.label_positions.push_back(static_cast<int>(seq.tokens.size()) - 1);
  seq.labels.push_back(token);
  seq.keyframes.push_back(keyframe ? 1 : 0);
}

const std::vector<float>& embedding_at(const RecordedEpisode& episode, int step) {
  const auto& e = episode.steps[static_cast<size_t>(step)].embedding;
  if (e.empty())
    throw Error("train: episode " + std::to_string(episode.episode_id) +
                " has no embedding for step " + std::to_string(step) + ", which the window needs");
  return e;
}

const std::shared_ptr<const std::vector<float>>& features_at(const RecordedEpisode& episode,
                                                             int step) {
  const auto& f = episode.steps[static_cast<size_t>(step)].tower_features;
  if (!f)
    throw Error("train: episode " + std::to_string(episode.episode_id) +
                " has no tower features for step " + std::to_string(step) +
                ", which a sequence for the projector's training needs");
  return f;
}

// Which rows of the frames a sequence shows come in, in position order: frame slots in order
// of first use.
class RowSources {
 public:
  RowSources(TrainingSequence& seq, int tokens_per_frame) : seq_(seq), tokens_(tokens_per_frame) {}

  void add(const std::shared_ptr<const std::vector<float>>& features, int token) {
    auto it = std::find(seq_.frames.begin(), seq_.frames.end(), features);
    if (it == seq_.frames.end()) it = seq_.frames.insert(seq_.frames.end(), features);
    seq_.image_sources.push_back(static_cast<int32_t>(it - seq_.frames.begin()) * tokens_ + token);
  }
  void add_frame(const std::shared_ptr<const std::vector<float>>& features) {
    for (int t = 0; t < tokens_; ++t) add(features, t);
  }

 private:
  TrainingSequence& seq_;
  int tokens_;
};

}  // namespace

WindowSequenceBuilder::WindowSequenceBuilder(const LanguageModel& llm, const DriverOptions& options,
                                             int tokens_per_frame, int features_layer)
    : llm_(llm),
      options_(options),
      decoder_(llm, true, options.min_chunk_actions, options.max_chunk_actions),
      tokens_per_frame_(tokens_per_frame),
      grid_(prune::token_grid(tokens_per_frame)),
      features_layer_(features_layer) {}

int32_t WindowSequenceBuilder::action_token(Action action) const {
  return decoder_.chunk_tokens({action}).front();
}

std::vector<int32_t> WindowSequenceBuilder::candidate_tokens() const {
  std::vector<int32_t> ids =
      decoder_.chunk_tokens({Action::Stop, Action::Forward, Action::TurnLeft, Action::TurnRight});
  ids.push_back(decoder_.end_token());
  return ids;
}

void WindowSequenceBuilder::append_segments(TrainingSequence& seq,
                                            const std::vector<Segment>& segments) const {
  const size_t dim = static_cast<size_t>(llm_.embedding_dim());
  for (const Segment& s : segments) {
    if (s.is_text()) {
      append_tokens(seq, s.tokens.empty() ? llm_.tokenize(s.text) : s.tokens);
      continue;
    }
    if (s.embeddings.size() % dim != 0)
      throw Error("train: an image block of " + std::to_string(s.embeddings.size()) +
                  " floats, expected a multiple of the LLM width " + std::to_string(dim));
    seq.tokens.insert(seq.tokens.end(), s.embeddings.size() / dim, -1);
    seq.image_rows.insert(seq.image_rows.end(), s.embeddings.begin(), s.embeddings.end());
  }
}

TrainingSequence WindowSequenceBuilder::frame_turn(
    std::vector<float> embedding, Action action,
    std::shared_ptr<const std::vector<float>> features) const {
  TrainingSequence seq;
  if (tower_features()) {
    if (!features)
      throw Error(
          "train: a single-frame turn without the frame's tower features, which the "
          "projector's training needs");
    RowSources(seq, tokens_per_frame_).add_frame(features);
    seq.frames_layer = features_layer_;
  }
  append_segments(
      seq, driver::later_turn(std::move(embedding), false, driver::streamvln_image_phrases()[0]));
  append_tokens(seq, decoder_.header());
  // Not a keyframe: --keyframe-weight weights what the action history in a window predicts
  // badly, and a lone frame has no history.
  label_next(seq, action_token(action), false);
  return seq;
}

std::vector<TrainingSequence> WindowSequenceBuilder::build(const RecordedEpisode& episode) const {
  const std::string phrase = driver::streamvln_image_phrases()[0];
  const size_t dim = static_cast<size_t>(llm_.embedding_dim());
  const auto& steps = episode.steps;
  if (tower_features() && episode.features_layer != features_layer_)
    throw Error("train: episode " + std::to_string(episode.episode_id) +
                " holds the hidden states entering tower layer " +
                std::to_string(episode.features_layer) + ", expected layer " +
                std::to_string(features_layer_) + " (-1: none recorded)");
  std::vector<TrainingSequence> windows;
  bool open = false, pending_end = false;
  int32_t previous_action = -1;  // the last action token in the open window's context
  auto add_segments = [&](const std::vector<Segment>& segments) {
    TrainingSequence& seq = windows.back();
    if (pending_end) seq.tokens.push_back(decoder_.end_token());
    pending_end = false;
    append_segments(seq, segments);
  };

  for (int t = 0; t < static_cast<int>(steps.size()); ++t) {
    if (t > 0 && t % options_.window_steps == 0) open = false;
    const RecordedStep& step = steps[static_cast<size_t>(t)];
    if (!step.call) continue;
    if (!open) {
      windows.emplace_back();
      RowSources sources(windows.back(), tokens_per_frame_);
      std::vector<std::vector<float>> memory;
      if (t > 0) {
        const auto memory_at = driver::memory_steps(t, options_.memory_frames);
        std::vector<const std::vector<float>*> embeddings;
        std::vector<std::vector<float>> row_ids;
        std::vector<const prune::CellVoxels*> cells;
        for (size_t f = 0; f < memory_at.size(); ++f) {
          const auto& e = embedding_at(episode, memory_at[f]);
          if (e.size() != static_cast<size_t>(tokens_per_frame_) * dim)
            throw Error("train: episode " + std::to_string(episode.episode_id) + " step " +
                        std::to_string(memory_at[f]) + ": an embedding of " +
                        std::to_string(e.size()) + " floats, expected " +
                        std::to_string(tokens_per_frame_) + " tokens x " + std::to_string(dim));
          embeddings.push_back(&e);
          const RecordedStep& m = steps[static_cast<size_t>(memory_at[f])];
          cells.push_back(m.has_cells ? &m.cells : nullptr);
          std::vector<float> ids(static_cast<size_t>(tokens_per_frame_));
          for (int r = 0; r < tokens_per_frame_; ++r)
            ids[static_cast<size_t>(r)] = static_cast<float>(f * tokens_per_frame_ + r);
          row_ids.push_back(std::move(ids));
        }
        // The driver's pruning, run on one-float rows naming (memory frame, token): the kept
        // names give the kept rows and, for the projector's training, their sources.
        for (const auto& kept : prune::prune_memory_blocks(memory_at, row_ids, cells, grid_, 1,
                                                           options_.prune, nullptr)) {
          std::vector<float> block;
          for (float id : kept) {
            const int row = static_cast<int>(id);
            const size_t f = static_cast<size_t>(row / tokens_per_frame_);
            const size_t token = static_cast<size_t>(row % tokens_per_frame_);
            const auto first = embeddings[f]->begin() + static_cast<std::ptrdiff_t>(token * dim);
            block.insert(block.end(), first, first + static_cast<std::ptrdiff_t>(dim));
            if (tower_features())
              sources.add(features_at(episode, memory_at[f]), static_cast<int>(token));
          }
          memory.push_back(std::move(block));
        }
      }
      if (tower_features()) sources.add_frame(features_at(episode, t));
      pending_end = false;
      previous_action = -1;
      add_segments(driver::window_first_turn(episode.instruction, t > 0, memory,
                                             embedding_at(episode, t), false, phrase));
      open = true;
    } else {
      if (tower_features())
        RowSources(windows.back(), tokens_per_frame_).add_frame(features_at(episode, t));
      add_segments(driver::later_turn(embedding_at(episode, t), false, phrase));
    }
    TrainingSequence& seq = windows.back();
    append_tokens(seq, decoder_.header());
    const auto chunk = decoder_.chunk_tokens(step.chunk);
    for (size_t j = 0; j < chunk.size(); ++j) {
      const size_t at = static_cast<size_t>(t) + j;
      if (at < steps.size()) {
        const int32_t wanted = action_token(steps[at].expert);
        label_next(seq, wanted, wanted != previous_action);
      }
      seq.tokens.push_back(chunk[j]);
      previous_action = chunk[j];
    }
    if (static_cast<size_t>(t) + chunk.size() <= steps.size())
      label_next(seq, decoder_.end_token(), false);
    pending_end = true;
  }
  if (tower_features())
    for (TrainingSequence& w : windows) w.frames_layer = features_layer_;
  return windows;
}

}  // namespace edgevln::train
