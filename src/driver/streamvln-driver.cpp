// The driver: StreamVLN's streaming loop (docs/driver.md) over the public model interfaces.
//
// Both strategies build the same token sequence in the KV cache and pick every token with the
// same AnswerDecoder, so they return the same actions. The fast one gets there with less work:
// frames are encoded once and their embeddings cached, the system+instruction prefix survives
// window resets, and the previous chunk is drafted after the prompt and verified in the same
// forward pass (greedy speculative decoding: rejected positions leave the cache). The pipelined
// one keeps the faithful strategy's cache bit for bit, and does the work that costs it on a
// worker thread while the robot moves: memory frames are encoded as they arrive, the next
// window's prefix is prefilled on a second LLM sequence (WindowPrefix), and an answer taken
// from a verified draft is decoded again token by token. Batches
// differ between the strategies and llama.cpp's kernels are not batch-invariant, so a close
// decision of the fast or pipelined strategy is redone the faithful way (FaithfulReplay).
#include <edgevln/edgevln.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <deque>
#include <exception>
#include <mutex>
#include <optional>
#include <utility>

#include "common/elapsed.h"
#include "common/splitmix64.h"

#include "driver/action-parser.h"
#include "driver/answer-decoder.h"
#include "driver/background-worker.h"
#include "driver/faithful-replay.h"
#include "driver/frame-cache.h"
#include "driver/margin-guard.h"
#include "driver/memory-schedule.h"
#include "driver/streamvln-prompt.h"
#include "driver/window-prefix.h"
#include "prune/voxel-pruner.h"
#include "stop/head-inputs.h"
#include "stop/stop-trigger.h"
#include "vision/image-resize.h"

namespace edgevln::driver {

namespace {

// The LLM's interrupt for a scope (a background job's passes): cleared however the scope ends.
class InterruptScope {
 public:
  InterruptScope(LanguageModel& llm, std::function<bool()> interrupted) : llm_(llm) {
    llm_.set_interrupt(std::move(interrupted));
  }
  ~InterruptScope() { llm_.set_interrupt({}); }
  InterruptScope(const InterruptScope&) = delete;
  InterruptScope& operator=(const InterruptScope&) = delete;

 private:
  LanguageModel& llm_;
};

class StreamVlnDriver final : public Driver {
 public:
  StreamVlnDriver(VisionEncoder& vision, LanguageModel& llm, const DriverOptions& options,
                  const StopHead* stop_head);

  void reset(const std::string& instruction) override;
  StepResult step(const Observation& observation) override;
  DriverMemory memory() const override;
  const DriverOptions& options() const override { return options_; }
  void pause_background() override {
    if (worker_) worker_->pause();
  }
  void resume_background() override {
    if (worker_) worker_->resume();
  }
  void finish_background() override {
    if (worker_) worker_->wait_until_idle();
  }

 private:
  bool fast() const { return options_.strategy != DriverOptions::Strategy::Faithful; }
  bool pipelined() const { return options_.strategy == DriverOptions::Strategy::Pipelined; }
  bool guarded() const { return fast() && options_.redo_margin > 0; }
  // The fast strategy logs the window's turns to rebuild them for a redo.
  bool replays() const { return guarded() && !pipelined(); }
  void call_model(int step, StepResult& result);
  // The frame's embedding, encoded now unless cached; `tower_mean` receives the tower mean
  // when the frame is encoded (always, for a call's own frame).
  std::vector<float> embedding_of(int step, StepResult& result,
                                  std::vector<float>* tower_mean = nullptr);
  // The same, or nothing when the frame is not (or no longer) cached.
  std::optional<std::vector<float>> encode_cached(int step, StepResult& result,
                                                  std::vector<float>* tower_mean = nullptr);
  // The memory frames at `steps`, pruned together (their pruning stats into `stats`).
  std::vector<std::vector<float>> memory_blocks(const std::vector<int>& steps, StepResult& result,
                                                PruneStats* stats);
  // Truncates the cache to the longest prefix of `tokens` it holds (the same tokens at the
  // same positions) and returns the rest.
  std::vector<int32_t> reuse_cached_prefix(std::vector<int32_t> tokens);
  // Appends the prompt and decodes the answer greedily: with `draft_chunk` the previous chunk
  // is drafted and verified in the same pass, otherwise token by token as StreamVLN does.
  std::vector<int32_t> decode_answer(std::vector<Segment> segments, StepResult& result,
                                     bool draft_chunk, DecisionTrace* trace);
  // Greedy decoding from the logits `logits_for(k)` that verify draft[k] (null for a token the
  // decoder forces): drafted tokens, already in the cache, are accepted while the choice agrees,
  // then the answer goes on token by token.
  std::vector<int32_t> decode_greedy(const std::function<const float*(size_t)>& logits_for,
                                     const std::vector<int32_t>& draft, StepResult& result,
                                     DecisionTrace* trace);
  void redo_close_decision(StepResult& result, std::vector<int32_t>& answer,
                           const DecisionTrace& first_trace);
  // Pipelined: decodes the last answer again token by token, as the faithful strategy decoded
  // it; false when `yield` or an interrupt stopped it first.
  bool redecode_answer(const std::function<bool()>& yield);
  bool rank_decision(StepResult& result);
  // The image phrase of the next call, drawn from `state`.
  std::string phrase_at(uint64_t& state) const;
  // Pipelined: background jobs, the next window's prefix and the jobs that extend it.
  void post_background_job(std::function<void()> job);
  // The prefix of the window opening at `window_start`, whose first call draws `phrase`.
  void begin_next_prefix(int window_start, const std::string& phrase);
  std::vector<int32_t> window_opening_tokens(int window_start, const std::string& phrase) const;
  WindowPrefix::RunRows run_rows(StepResult& tally);
  void plan_background();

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
  mutable std::mutex frames_mutex_;  // the frame cache: the worker encodes into it
  FrameCache frames_;

  // The faithful redo of close decisions.
  FaithfulReplay replay_;
  float episode_redo_margin_ = 0;  // options_.redo_margin, raised by this episode's redos
  // A call of the open window was redone: the cache is the faithful strategy's since, and the
  // window's later calls are computed its way directly (close decisions come together).
  bool window_faithful_ = false;

  int window_sequence_ = 0;  // the LLM sequence that holds the open window
  // Pipelined: the next window's prefix, on the other sequence. Jobs extend it; the driver's
  // thread begins it and uses it only while the worker is paused.
  WindowPrefix next_prefix_;
  // Pipelined: the last answer, to be decoded again from `answer_start_` (-1: nothing to do).
  int answer_start_ = -1;
  std::vector<int32_t> answer_tokens_;
  size_t answer_redone_ = 0;
  int prompt_end_ = 0;             // where the last call's prompt ended
  std::vector<float> prompt_row_;  // ... and the logits of its last position
  std::atomic<bool> catch_up_queued_{false};
  std::atomic<uint64_t> episode_{0};
  std::exception_ptr background_error_;  // guarded by frames_mutex_

  const StopHead* stop_head_;
  StopTrigger stop_trigger_;
  bool wants_vision_ = false;
  int head_tap_index_ = -1;  // the head's layer among llm_.tap_layers()
  std::unique_ptr<StopHead::Episode> stop_episode_;
  stop::TriggerState trigger_state_{StopTrigger{}};
  bool stop_head_fired_ = false;            // this episode's: the head ends an episode once
  std::vector<float> instruction_feature_;  // for a head that reads the instruction

  // Last: destroyed first, so that no job outlives what it uses.
  std::unique_ptr<BackgroundWorker> worker_;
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
  if (!std::isfinite(options.redo_margin))
    throw Error("driver: redo_margin must be finite (negative: calibrate, 0: never redo)");
  if (options.strategy == DriverOptions::Strategy::Pipelined && llm.sequence_count() < 2)
    throw Error(
        "driver: the pipelined strategy prefills the next window on a second LLM "
        "sequence, but the LLM was loaded with " +
        std::to_string(llm.sequence_count()) + " (LanguageModel::Options::sequences = 2)");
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
  if (!fast()) options_.redo_margin = 0;
  if (options_.redo_margin < 0)
    options_.redo_margin = kRedoMarginPerDifference * probe_batch_variation(vision, llm, decoder_);
  reset("");
  // After the first reset: background work starts with the caller's reset, not before.
  if (options.strategy == DriverOptions::Strategy::Pipelined)
    worker_ = std::make_unique<BackgroundWorker>();
}

DriverMemory StreamVlnDriver::memory() const {
  std::lock_guard<std::mutex> lock(frames_mutex_);
  DriverMemory m = frames_.memory();
  m.redo_log_bytes = replay_.bytes();
  m.prefix_rows_bytes = next_prefix_.row_bytes();
  return m;
}

void StreamVlnDriver::reset(const std::string& instruction) {
  if (worker_) {
    worker_->pause();
    worker_->drop_queued();
    catch_up_queued_ = false;
  }
  instruction_ = instruction;
  step_ = 0;
  window_open_ = false;
  pending_stop_ = -1;
  queue_.clear();
  last_chunk_.assign(4, Action::Forward);
  phrase_state_ = options_.phrase_seed;
  {
    std::lock_guard<std::mutex> lock(frames_mutex_);
    frames_.clear();
    background_error_ = nullptr;
  }
  replay_.clear();
  episode_redo_margin_ = options_.redo_margin;
  ++episode_;
  next_prefix_.clear();
  answer_start_ = -1;
  if (stop_head_) {
    stop_episode_ = stop_head_->begin_episode();
    trigger_state_ = stop::TriggerState(stop_trigger_);
    stop_head_fired_ = false;
    if (stop_head_->instruction_width() > 0)
      instruction_feature_ = stop::instruction_embedding(llm_, instruction);
  }
  if (worker_) {
    uint64_t state = phrase_state_;  // the first call's phrase, not drawn yet
    begin_next_prefix(0, phrase_at(state));
    plan_background();
    worker_->resume();
  }
}

std::string StreamVlnDriver::phrase_at(uint64_t& state) const {
  const auto& phrases = streamvln_image_phrases();
  if (!options_.random_image_phrase) return phrases[0];
  return phrases[splitmix64(&state) % phrases.size()];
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
    CachedFrame frame;
    frame.image =
        fast() ? vision::resize_bicubic_pil(observation.rgb, size, size) : observation.rgb;
    if (memory_candidate && options_.prune.enabled && observation.has_depth &&
        observation.has_pose) {
      const auto prune_start = Clock::now();
      frame.cells = prune::compute_cell_voxels(observation, grid_, options_.prune);
      frame.has_cells = true;
      result.timings.prune_ms += ms_since(prune_start);
    }
    std::lock_guard<std::mutex> lock(frames_mutex_);
    frames_.put(step_, std::move(frame));
  }

  if (calls) {
    if (worker_) result.timings.wait_ms = worker_->pause();
    try {
      {
        std::lock_guard<std::mutex> lock(frames_mutex_);
        if (background_error_) std::rethrow_exception(std::exchange(background_error_, nullptr));
      }
      call_model(step_, result);
    } catch (...) {
      if (worker_) worker_->resume();
      throw;
    }
    if (worker_) worker_->resume();
  } else if (worker_ && memory_candidate) {
    const int frame_step = step_;
    post_background_job([this, frame_step] {
      StepResult tally;
      encode_cached(frame_step, tally);  // evicted meanwhile: no window wants it any more
    });
  }
  result.action = queue_.front();
  queue_.pop_front();
  ++step_;
  if (fast()) {
    std::lock_guard<std::mutex> lock(frames_mutex_);
    frames_.evict(step_, schedule_);
  }
  if (worker_) {
    plan_background();
    result.timings.background_ms = worker_->take_busy_ms();
  }
  result.timings.total_ms = ms_since(start);
  return result;
}

void StreamVlnDriver::post_background_job(std::function<void()> job) {
  worker_->post([this, job = std::move(job)] {
    try {
      job();
    } catch (...) {
      std::lock_guard<std::mutex> lock(frames_mutex_);
      if (!background_error_) background_error_ = std::current_exception();
    }
  });
}

void StreamVlnDriver::begin_next_prefix(int window_start, const std::string& phrase) {
  auto steps =
      window_start > 0 ? memory_steps(window_start, options_.memory_frames) : std::vector<int>{};
  auto runs = prune::independent_runs(steps, options_.prune);
  next_prefix_.begin(1 - window_sequence_, window_opening_tokens(window_start, phrase),
                     std::move(steps), std::move(runs));
}

// The first segment of a window's first turn: the opening text, which the first window's turn
// continues with the image phrase.
std::vector<int32_t> StreamVlnDriver::window_opening_tokens(int window_start,
                                                            const std::string& phrase) const {
  if (window_start > 0) return llm_.tokenize(window_opening_text(instruction_, true));
  return llm_.tokenize(window_first_turn(instruction_, false, {}, {}, false, phrase)[0].text);
}

WindowPrefix::RunRows StreamVlnDriver::run_rows(StepResult& tally) {
  return [this, &tally](const std::vector<int>& steps, PruneStats& stats) {
    std::vector<float> rows;
    for (const auto& block : memory_blocks(steps, tally, &stats))
      rows.insert(rows.end(), block.begin(), block.end());
    return rows;
  };
}

// One job at a time catches up: the last answer decoded again (the next call needs it), then
// the next window's prefix extended with what has become final. It stops between forward passes,
// or interrupts one, when a call (or a pause from outside) wants the models.
void StreamVlnDriver::plan_background() {
  if (catch_up_queued_.exchange(true)) return;
  const int arrived_before = step_;
  const uint64_t episode = episode_;
  BackgroundWorker* worker = worker_.get();
  post_background_job([this, worker, arrived_before, episode] {
    catch_up_queued_ = false;
    if (episode_ != episode) return;
    const auto yield = [worker] { return worker->pause_requested(); };
    const InterruptScope interruptible(llm_, yield);
    StepResult tally;
    if (redecode_answer(yield) && !yield() && !next_prefix_.empty())
      next_prefix_.extend(llm_, arrived_before, run_rows(tally), yield);
  });
}

bool StreamVlnDriver::redecode_answer(const std::function<bool()>& yield) {
  if (answer_start_ < 0) return true;
  llm_.use_sequence(window_sequence_);
  try {
    if (answer_redone_ == 0) llm_.truncate(answer_start_);
    while (answer_redone_ < answer_tokens_.size()) {
      llm_.append_tokens({answer_tokens_[answer_redone_]});
      ++answer_redone_;
      if (answer_redone_ < answer_tokens_.size() && yield()) return false;
    }
  } catch (const Interrupted&) {  // the token's pass left the cache as it was
    return false;
  }
  answer_start_ = -1;
  return true;
}

std::vector<float> StreamVlnDriver::embedding_of(int step, StepResult& result,
                                                 std::vector<float>* tower_mean) {
  auto embedding = encode_cached(step, result, tower_mean);
  if (!embedding) throw Error("driver: frame of step " + std::to_string(step) + " is not cached");
  return std::move(*embedding);
}

std::optional<std::vector<float>> StreamVlnDriver::encode_cached(int step, StepResult& result,
                                                                 std::vector<float>* tower_mean) {
  Image image;
  {
    std::lock_guard<std::mutex> lock(frames_mutex_);
    CachedFrame* frame = frames_.find(step);
    if (!frame) return std::nullopt;
    // A call's frame enters the cache at its own step, so it is never encoded before its call.
    if (fast() && !frame->embedding.empty()) return frame->embedding;
    image = frame->image;
  }
  VisionTiming timing;
  auto embedding = vision_.encode(image, &timing, tower_mean);
  result.timings.vision_ms += timing.preprocess_ms + timing.compute_ms;
  ++result.frames_encoded;
  if (fast()) {  // StreamVLN re-encodes every image it needs, every time
    std::lock_guard<std::mutex> lock(frames_mutex_);
    if (CachedFrame* frame = frames_.find(step)) frame->embedding = embedding;
  }
  return embedding;
}

std::vector<std::vector<float>> StreamVlnDriver::memory_blocks(const std::vector<int>& steps,
                                                               StepResult& result,
                                                               PruneStats* stats) {
  std::vector<std::vector<float>> blocks;
  for (int s : steps) blocks.push_back(embedding_of(s, result));
  if (!options_.prune.enabled || blocks.empty()) return blocks;

  const auto start = Clock::now();
  std::vector<prune::CellVoxels> cells(steps.size());
  std::vector<const prune::CellVoxels*> cell_pointers;
  {
    std::lock_guard<std::mutex> lock(frames_mutex_);
    for (size_t i = 0; i < steps.size(); ++i) {
      const CachedFrame* frame = frames_.find(steps[i]);
      if (frame && frame->has_cells) cells[i] = frame->cells;
      cell_pointers.push_back(frame && frame->has_cells ? &cells[i] : nullptr);
    }
  }
  auto kept =
      prune::prune_memory_blocks(steps, blocks, cell_pointers, grid_,
                                 static_cast<size_t>(llm_.embedding_dim()), options_.prune, stats);
  result.timings.prune_ms += ms_since(start);
  return kept;
}

std::vector<int32_t> StreamVlnDriver::reuse_cached_prefix(std::vector<int32_t> tokens) {
  size_t common = 0;
  while (common < tokens.size() && common < cached_prefix_.size() &&
         static_cast<int>(common) < llm_.position() && tokens[common] == cached_prefix_[common])
    ++common;
  llm_.truncate(static_cast<int>(common));
  cached_prefix_ = tokens;
  return std::vector<int32_t>(tokens.begin() + static_cast<std::ptrdiff_t>(common), tokens.end());
}

void StreamVlnDriver::call_model(int step, StepResult& result) {
  result.generated = true;
  const bool tap = !llm_.tap_layers().empty();
  std::vector<float>* tower_mean = wants_vision_ ? &result.vision_feature : nullptr;
  const std::string phrase = phrase_at(phrase_state_);
  std::vector<Segment> segments;
  llm_.use_sequence(window_sequence_);
  if (!window_open_) {
    result.window_start = true;
    const bool with_memory = step > 0;
    std::vector<std::vector<float>> memory;
    int prefix_positions = 0;
    double prefix_ms = 0;
    if (pipelined()) {
      // What the worker has not appended of this window's prefix is appended now, in the
      // same passes; a window that opened later than foreseen may need other memory frames.
      answer_start_ = -1;  // the last window's cache is dropped with its answer
      const auto steps =
          with_memory ? memory_steps(step, options_.memory_frames) : std::vector<int>{};
      if (!next_prefix_.is_for(window_opening_tokens(step, phrase), steps))
        begin_next_prefix(step, phrase);
      const auto prefix_start = Clock::now();
      const double before = result.timings.vision_ms + result.timings.prune_ms;
      prefix_positions =
          next_prefix_.extend(llm_, step + 1, run_rows(result), [] { return false; });
      prefix_ms =
          ms_since(prefix_start) - (result.timings.vision_ms + result.timings.prune_ms - before);
      window_sequence_ = next_prefix_.sequence();
      result.prune = next_prefix_.prune();  // the memory rows are in the cache: none to build
    } else if (with_memory) {
      memory = memory_blocks(memory_steps(step, options_.memory_frames), result, &result.prune);
    }
    segments = window_first_turn(instruction_, with_memory, memory,
                                 embedding_of(step, result, tower_mean), tap, phrase);
    if (replays()) {
      replay_.clear();
      replay_.add_turn(segments);
    }
    window_faithful_ = false;
    if (pipelined()) {
      // The window's sequence holds the opening text (the first segment) and the memory rows.
      segments.erase(segments.begin());
      begin_next_prefix((step / options_.window_steps + 1) * options_.window_steps, phrase);
    } else if (fast()) {
      // Keep the longest cached prefix of the first text segment; it is the same tokens at
      // the same positions, so reusing it changes nothing but the time.
      segments[0] = Segment::from_tokens(reuse_cached_prefix(llm_.tokenize(segments[0].text)));
    } else {
      llm_.truncate(0);
    }
    pending_stop_ = -1;
    window_open_ = true;
    result.prefill_tokens = prefix_positions;
    result.timings.prefill_ms = prefix_ms;
  } else {
    if (pipelined()) redecode_answer([] { return false; });
    segments = later_turn(embedding_of(step, result, tower_mean), tap, phrase);
    if (replays()) replay_.add_turn(segments);
    if (pending_stop_ >= 0)
      segments.insert(segments.begin(), Segment::from_tokens({pending_stop_}));
  }
  DecisionTrace trace(decoder_.choosable_tokens());
  const bool may_redo = guarded() && !window_faithful_;
  auto tokens = decode_answer(std::move(segments), result, fast() && !window_faithful_,
                              may_redo ? &trace : nullptr);
  if (window_faithful_) {
    result.redone = true;
  } else if (may_redo && result.decision_margin < episode_redo_margin_) {
    redo_close_decision(result, tokens, trace);
    window_faithful_ = !pipelined();
  }
  if (replays()) replay_.set_answer(tokens);
  if (pipelined() && !result.redone) {
    // Its drafted tokens were computed in one pass: the worker decodes them again one by one,
    // and a final stop token enters the cache with the next turn, as in the faithful loop.
    answer_start_ = prompt_end_;
    answer_tokens_ = tokens;
    answer_redone_ = 0;
    pending_stop_ = -1;
    if (!answer_tokens_.empty() && decoder_.is_stop(answer_tokens_.back())) {
      pending_stop_ = answer_tokens_.back();
      answer_tokens_.pop_back();
    }
  }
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

void StreamVlnDriver::redo_close_decision(StepResult& result, std::vector<int32_t>& answer,
                                          const DecisionTrace& first_trace) {
  const auto start = Clock::now();
  StepResult redo;
  DecisionTrace trace(decoder_.choosable_tokens());
  if (pipelined()) {
    // The prompt is in the cache as the faithful strategy computes it: only the answer is
    // decoded again, token by token from the prompt's own logits.
    llm_.truncate(prompt_end_);
    decoder_.begin();
    answer = decode_greedy(
        [this](size_t k) -> const float* { return k == 0 ? prompt_row_.data() : nullptr; }, {},
        redo, &trace);
  } else {
    answer = decode_answer(replay_.rebuild(llm_, decoder_.stop_tokens()), redo, false, &trace);
    result.features = std::move(redo.features);
  }
  episode_redo_margin_ = std::max(episode_redo_margin_,
                                  kRedoMarginPerDifference * trace.largest_difference(first_trace));
  result.redone = true;
  result.decision_margin = redo.decision_margin;
  result.timings.redo_ms = ms_since(start);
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
                                                    StepResult& result, bool draft_chunk,
                                                    DecisionTrace* trace) {
  decoder_.begin();
  std::vector<int32_t> draft;
  if (draft_chunk) {
    draft = decoder_.header();
    const auto chunk = decoder_.chunk_tokens(last_chunk_);
    draft.insert(draft.end(), chunk.begin(), chunk.end());
    draft.push_back(decoder_.end_token());
    segments.push_back(Segment::from_tokens(draft));
  }
  // Row r of the kept logits verifies draft[first_row + r]; the header tokens the decoder forces
  // need none, nothing needs the row after the last drafted token, and the pipelined strategy
  // keeps the prompt's own last row (which verifies draft[0]) for a redo.
  const size_t forced = draft.empty() ? 0 : decoder_.forced_header_tokens();
  const size_t first_row = pipelined() ? 0 : forced;
  const LogitRows rows =
      draft.empty() ? LogitRows{} : LogitRows{static_cast<int>(draft.size() - first_row), 1};
  const auto prefill = llm_.append(segments, rows);
  result.prefill_tokens += prefill.tokens - static_cast<int>(draft.size());
  result.timings.prefill_ms += prefill.ms;
  result.timings.tap_ms += prefill.tap_ms;
  prompt_end_ = llm_.position() - static_cast<int>(draft.size());
  if (pipelined() && !draft.empty())
    prompt_row_.assign(llm_.logit_row(0), llm_.logit_row(0) + llm_.vocab_size());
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
  return decode_greedy(
      [&](size_t k) {
        return k < forced ? nullptr : llm_.logit_row(static_cast<int>(k - first_row));
      },
      draft, result, trace);
}

std::vector<int32_t> StreamVlnDriver::decode_greedy(
    const std::function<const float*(size_t)>& logits_for, const std::vector<int32_t>& draft,
    StepResult& result, DecisionTrace* trace) {
  float& margin = result.decision_margin;
  auto choose = [&](const float* logits) {
    const int32_t token = decoder_.select(logits, &margin);
    if (trace && logits) trace->record(logits, llm_.vocab_size(), token);
    return token;
  };
  const auto decode_start = Clock::now();
  std::vector<int32_t> answer;
  int32_t next = choose(logits_for(0));
  // The draft sits in the cache already: accept its tokens while greedy decoding agrees.
  size_t accepted = 0;
  while (accepted < draft.size() && next == draft[accepted]) {
    decoder_.accept(next);
    answer.push_back(next);
    ++accepted;
    if (decoder_.is_stop(next)) break;
    next = choose(logits_for(accepted));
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
      next = choose(llm_.logit_row(llm_.logit_row_count() - 1));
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
