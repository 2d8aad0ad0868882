// The driver: StreamVLN's streaming loop (docs/driver.md) over the public model interfaces.
//
// Both strategies build the same token sequence in the KV cache and pick every token with the
// same AnswerDecoder, so they return the same actions. The fast one gets there with less work:
// frames are encoded once and their embeddings cached, the system+instruction prefix survives
// window resets, and the previous chunk is drafted after the prompt and verified in the same
// forward pass (greedy speculative decoding: rejected positions leave the cache).
#include <edgevln/edgevln.h>

#include <algorithm>
#include <deque>

#include "common/elapsed.h"
#include "common/splitmix64.h"

#include "driver/action-parser.h"
#include "driver/answer-decoder.h"
#include "driver/frame-cache.h"
#include "driver/memory-schedule.h"
#include "driver/streamvln-prompt.h"
#include "prune/voxel-pruner.h"
#include "stop/head-inputs.h"
#include "stop/stop-trigger.h"
#include "vision/image-resize.h"

namespace edgevln::driver {

namespace {

class StreamVlnDriver final : public Driver {
 public:
  StreamVlnDriver(VisionEncoder& vision, LanguageModel& llm, const DriverOptions& options,
                  const StopHead* stop_head);

  void reset(const std::string& instruction) override;
  StepResult step(const Observation& observation) override;
  DriverMemory memory() const override { return frames_.memory(); }
  const DriverOptions& options() const override { return options_; }

 private:
  bool fast() const { return options_.strategy == DriverOptions::Strategy::Fast; }
  void call_model(int step, StepResult& result);
  // The frame's embedding, encoded now unless cached; `tower_mean` receives the tower mean
  // when the frame is encoded (always, for a call's own frame).
  const std::vector<float>& embedding_of(int step, StepResult& result,
                                         std::vector<float>* tower_mean = nullptr);
  std::vector<std::vector<float>> memory_blocks(int window_start, StepResult& result);
  std::vector<int32_t> decode_answer(std::vector<Segment> segments, StepResult& result);
  bool rank_decision(StepResult& result);
  std::string next_phrase();

  VisionEncoder& vision_;
  LanguageModel& llm_;
  DriverOptions options_;
  AnswerDecoder decoder_;
  int grid_ = 0;
  WindowSchedule schedule_;

  std::string instruction_;
  int step_ = 0;
  bool window_open_ = false;
  int32_t pending_stop_ = -1;  // the previous answer's stop token, not yet in the cache
  std::deque<Action> queue_;
  std::vector<Action> last_chunk_;
  std::vector<int32_t> cached_prefix_;  // fast: tokens of the cache's first text segment
  uint64_t phrase_state_ = 0;
  FrameCache frames_;
  std::vector<float> scratch_embedding_;  // faithful: this call's re-encoded frame

  const StopHead* stop_head_;
  StopTrigger stop_trigger_;
  bool wants_vision_ = false;
  int head_tap_index_ = -1;  // the head's layer among llm_.tap_layers()
  std::unique_ptr<StopHead::Episode> stop_episode_;
  stop::TriggerState trigger_state_{StopTrigger{}};
  bool stop_head_fired_ = false;            // this episode's: the head ends an episode once
  std::vector<float> instruction_feature_;  // for a head that reads the instruction
};

StreamVlnDriver::StreamVlnDriver(VisionEncoder& vision, LanguageModel& llm,
                                 const DriverOptions& options, const StopHead* stop_head)
    : vision_(vision),
      llm_(llm),
      options_(options),
      decoder_(llm, options.constrain_to_actions, options.min_chunk_actions,
               options.max_chunk_actions),
      stop_head_(stop_head) {
  if (vision.embedding_dim() != llm.embedding_dim())
    throw Error("driver: the vision file projects to " + std::to_string(vision.embedding_dim()) +
                " but the LLM's embedding_length is " + std::to_string(llm.embedding_dim()));
  if (options.window_steps < 1 || options.memory_frames < 0 || options.max_new_tokens < 1)
    throw Error("driver: window_steps and max_new_tokens must be >= 1, memory_frames >= 0");
  if (options.prune.enabled) prune::check_prune_options(options.prune);
  if (options.constrain_to_actions &&
      (options.min_chunk_actions < 1 || options.max_chunk_actions < options.min_chunk_actions))
    throw Error("driver: chunk lengths " + std::to_string(options.min_chunk_actions) + ".." +
                std::to_string(options.max_chunk_actions) + ", expected 1 <= min <= max");
  llm.restrict_logits(options.restricted_head ? decoder_.choosable_tokens()
                                              : std::vector<int32_t>{});
  if (stop_head_) {
    stop_head_->check_backbone(vision, llm);
    stop_trigger_ = options.stop_trigger.value_or(stop_head_->trigger());
    const auto& taps = llm.tap_layers();
    if (stop_head_->tap_layer() >= 1)
      head_tap_index_ = static_cast<int>(
          std::find(taps.begin(), taps.end(), stop_head_->tap_layer()) - taps.begin());
  }
  wants_vision_ = options.vision_features || (stop_head_ && stop_head_->vision_width() > 0);
  grid_ = prune::token_grid(vision.tokens_per_frame());
  schedule_ = {options.window_steps, options.memory_frames,
               options.constrain_to_actions ? options.max_chunk_actions : 0};
  reset("");
}

void StreamVlnDriver::reset(const std::string& instruction) {
  instruction_ = instruction;
  step_ = 0;
  window_open_ = false;
  pending_stop_ = -1;
  queue_.clear();
  last_chunk_.assign(4, Action::Forward);
  phrase_state_ = options_.phrase_seed;
  frames_.clear();
  if (stop_head_) {
    stop_episode_ = stop_head_->begin_episode();
    trigger_state_ = stop::TriggerState(stop_trigger_);
    stop_head_fired_ = false;
    if (stop_head_->instruction_width() > 0)
      instruction_feature_ = stop::instruction_embedding(llm_, instruction);
  }
}

std::string StreamVlnDriver::next_phrase() {
  const auto& phrases = streamvln_image_phrases();
  if (!options_.random_image_phrase) return phrases[0];
  return phrases[splitmix64(&phrase_state_) % phrases.size()];
}

StepResult StreamVlnDriver::step(const Observation& observation) {
  const auto start = Clock::now();
  if (observation.rgb.width <= 0 || observation.rgb.height <= 0 ||
      observation.rgb.rgb.size() !=
          static_cast<size_t>(observation.rgb.width) * observation.rgb.height * 3)
    throw Error("driver: observation " + std::to_string(step_) + ": RGB image of " +
                std::to_string(observation.rgb.width) + "x" +
                std::to_string(observation.rgb.height) + " with " +
                std::to_string(observation.rgb.rgb.size()) + " bytes, expected width*height*3 > 0");
  StepResult result;
  result.step = step_;
  // StreamVLN drops the whole KV cache when the step index reaches a multiple of the window.
  if (step_ > 0 && step_ % options_.window_steps == 0) window_open_ = false;

  // Only a call frame or a future memory frame is ever encoded; the fast strategy keeps
  // nothing else, the faithful one keeps every image as StreamVLN does.
  const bool calls = queue_.empty();
  const bool memory_candidate = may_become_memory(step_, step_, schedule_);
  if (!fast() || calls || memory_candidate) {
    const int size = vision_.image_size();
    CachedFrame& frame = frames_.put(
        step_, fast() ? vision::resize_bicubic_pil(observation.rgb, size, size) : observation.rgb);
    if (memory_candidate && options_.prune.enabled && observation.has_depth &&
        observation.has_pose) {
      const auto prune_start = Clock::now();
      frame.cells = prune::compute_cell_voxels(observation, grid_, options_.prune);
      frame.has_cells = true;
      result.timings.prune_ms += ms_since(prune_start);
    }
  }

  if (calls) call_model(step_, result);
  result.action = queue_.front();
  queue_.pop_front();
  ++step_;
  if (fast()) frames_.evict(step_, schedule_);
  result.timings.total_ms = ms_since(start);
  return result;
}

const std::vector<float>& StreamVlnDriver::embedding_of(int step, StepResult& result,
                                                        std::vector<float>* tower_mean) {
  CachedFrame* frame = frames_.find(step);
  if (!frame) throw Error("driver: frame of step " + std::to_string(step) + " is not cached");
  // A call's frame enters the cache at its own step, so it is never encoded before its call.
  if (fast() && !frame->embedding.empty()) return frame->embedding;
  VisionTiming timing;
  auto embedding = vision_.encode(frame->image, &timing, tower_mean);
  result.timings.vision_ms += timing.preprocess_ms + timing.compute_ms;
  ++result.frames_encoded;
  if (!fast()) {  // StreamVLN re-encodes every image it needs, every time
    scratch_embedding_ = std::move(embedding);
    return scratch_embedding_;
  }
  frame->embedding = std::move(embedding);
  return frame->embedding;
}

std::vector<std::vector<float>> StreamVlnDriver::memory_blocks(int window_start,
                                                               StepResult& result) {
  const auto steps = memory_steps(window_start, options_.memory_frames);
  std::vector<std::vector<float>> blocks;
  for (int s : steps) blocks.push_back(embedding_of(s, result));
  if (!options_.prune.enabled || blocks.empty()) return blocks;

  const auto start = Clock::now();
  std::vector<const prune::CellVoxels*> cells;
  for (int s : steps) {
    const CachedFrame* frame = frames_.find(s);
    cells.push_back(frame->has_cells ? &frame->cells : nullptr);
  }
  auto kept = prune::prune_memory_blocks(steps, blocks, cells, grid_,
                                         static_cast<size_t>(llm_.embedding_dim()), options_.prune,
                                         &result.prune);
  result.timings.prune_ms += ms_since(start);
  return kept;
}

void StreamVlnDriver::call_model(int step, StepResult& result) {
  result.generated = true;
  const bool tap = !llm_.tap_layers().empty();
  std::vector<float>* tower_mean = wants_vision_ ? &result.vision_feature : nullptr;
  const std::string phrase = next_phrase();
  std::vector<Segment> segments;
  if (!window_open_) {
    result.window_start = true;
    auto memory = step > 0 ? memory_blocks(step, result) : std::vector<std::vector<float>>{};
    segments = window_first_turn(instruction_, step > 0, memory,
                                 embedding_of(step, result, tower_mean), tap, phrase);
    if (fast()) {
      // Keep the longest cached prefix of the first text segment; it is the same tokens at
      // the same positions, so reusing it changes nothing but the time.
      auto tokens = llm_.tokenize(segments[0].text);
      size_t common = 0;
      while (common < tokens.size() && common < cached_prefix_.size() &&
             static_cast<int>(common) < llm_.position() && tokens[common] == cached_prefix_[common])
        ++common;
      llm_.truncate(static_cast<int>(common));
      cached_prefix_ = tokens;
      segments[0] =
          Segment::from_tokens(std::vector<int32_t>(tokens.begin() + common, tokens.end()));
    } else {
      llm_.truncate(0);
    }
    pending_stop_ = -1;
    window_open_ = true;
  } else {
    segments = later_turn(embedding_of(step, result, tower_mean), tap, phrase);
    if (pending_stop_ >= 0)
      segments.insert(segments.begin(), Segment::from_tokens({pending_stop_}));
  }
  const auto tokens = decode_answer(std::move(segments), result);
  result.text = llm_.detokenize(tokens);
  result.chunk = parse_actions(result.text);
  last_chunk_ = result.chunk;
  // The head's STOP replaces the chunk's first action. The answer is decoded whatever the head
  // says and the head fires once an episode, so a driver stepped past its STOP goes on with the
  // rest of the chunk and calls the model when the backbone would.
  queue_.assign(result.chunk.begin(), result.chunk.end());
  if (rank_decision(result)) {
    result.stop_head_fired = true;
    queue_.front() = Action::Stop;
  }
}

bool StreamVlnDriver::rank_decision(StepResult& result) {
  if (!stop_episode_) return false;
  const auto start = Clock::now();
  StopHeadInputs inputs;
  if (head_tap_index_ >= 0)
    inputs.hidden = result.features.at(static_cast<size_t>(head_tap_index_)).data();
  if (stop_head_->vision_width() > 0) inputs.vision = result.vision_feature.data();
  if (stop_head_->instruction_width() > 0) inputs.instruction = instruction_feature_.data();
  result.stop_rank = stop_episode_->rank(inputs);
  const bool fire = trigger_state_.update(result.stop_rank) && !stop_head_fired_;
  stop_head_fired_ = stop_head_fired_ || fire;
  result.timings.stop_head_ms = ms_since(start);
  return fire;
}

std::vector<int32_t> StreamVlnDriver::decode_answer(std::vector<Segment> segments,
                                                    StepResult& result) {
  decoder_.begin();
  std::vector<int32_t> draft;
  if (fast()) {
    draft = decoder_.header();
    const auto chunk = decoder_.chunk_tokens(last_chunk_);
    draft.insert(draft.end(), chunk.begin(), chunk.end());
    draft.push_back(decoder_.end_token());
    segments.push_back(Segment::from_tokens(draft));
  }
  // Row r of the kept logits verifies draft[forced + r]; the header tokens the decoder forces
  // need none, and nothing needs the row after the last drafted token.
  const size_t forced = draft.empty() ? 0 : decoder_.forced_header_tokens();
  const LogitRows rows =
      draft.empty() ? LogitRows{} : LogitRows{static_cast<int>(draft.size() - forced), 1};
  auto logits_for = [&](size_t k) {
    return k < forced ? nullptr : llm_.logit_row(static_cast<int>(k - forced));
  };
  const auto prefill = llm_.append(segments, rows);
  result.prefill_tokens = prefill.tokens - static_cast<int>(draft.size());
  result.timings.prefill_ms = prefill.ms;
  result.timings.tap_ms = prefill.tap_ms;
  if (prefill.tapped_rows > 0) {
    const size_t dim = static_cast<size_t>(llm_.embedding_dim());
    for (const std::vector<float>& tapped : prefill.tapped) {
      std::vector<float> mean(dim, 0.0f);
      for (int r = 0; r < prefill.tapped_rows; ++r)
        for (size_t d = 0; d < dim; ++d) mean[d] += tapped[r * dim + d];
      for (auto& v : mean) v /= static_cast<float>(prefill.tapped_rows);
      result.features.push_back(std::move(mean));
    }
  }

  const auto decode_start = Clock::now();
  std::vector<int32_t> answer;
  float& margin = result.decision_margin;
  int32_t next = decoder_.select(logits_for(0), &margin);
  // The draft sits in the cache already: accept its tokens while greedy decoding agrees.
  size_t accepted = 0;
  while (accepted < draft.size() && next == draft[accepted]) {
    decoder_.accept(next);
    answer.push_back(next);
    ++accepted;
    if (decoder_.is_stop(next)) break;
    next = decoder_.select(logits_for(accepted), &margin);
  }
  result.drafted_tokens = static_cast<int>(draft.size());
  result.accepted_tokens = static_cast<int>(accepted);
  pending_stop_ = -1;
  const bool stopped_in_draft = !answer.empty() && decoder_.is_stop(answer.back());
  if (!stopped_in_draft) {
    if (accepted < draft.size())
      llm_.truncate(llm_.position() - static_cast<int>(draft.size() - accepted));
    // Sequential greedy decoding from the first token the draft got wrong.
    while (true) {
      if (decoder_.is_stop(next)) {
        answer.push_back(next);
        pending_stop_ = next;  // enters the cache with the next turn, as in StreamVLN
        break;
      }
      if (static_cast<int>(answer.size()) >= options_.max_new_tokens) break;
      decoder_.accept(next);
      answer.push_back(next);
      llm_.append_tokens({next});
      ++result.decode_steps;
      next = decoder_.select(llm_.logit_row(llm_.logit_row_count() - 1), &margin);
    }
  }
  result.timings.decode_ms = ms_since(decode_start);
  return answer;
}

}  // namespace

}  // namespace edgevln::driver

namespace edgevln {

std::unique_ptr<Driver> Driver::create(VisionEncoder& vision, LanguageModel& llm,
                                       const DriverOptions& options, const StopHead* stop_head) {
  return std::make_unique<driver::StreamVlnDriver>(vision, llm, options, stop_head);
}

}  // namespace edgevln
