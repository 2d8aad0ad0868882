// EdgeVLN public API.
//
// A StreamVLN-class vision-language navigation model run on llama.cpp: a vision GGUF
// (SigLIP tower + mlp2x_gelu projector + bilinear pooling) turns camera frames into
// blocks of LLM embeddings, and a Qwen2 LLM GGUF turns StreamVLN-format turns into
// action chunks. Every function reports bad input by throwing edgevln::Error whose
// message names the file, the field and what was expected.
#pragma once

#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace edgevln {

// The one exception type of the library: "where: what was found, what was expected".
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
};

// Thrown by a computation that was asked to stop (LanguageModel::set_interrupt).
class Interrupted : public Error {
 public:
  using Error::Error;
};

// VLN-CE action codes.
enum class Action : int { Stop = 0, Forward = 1, TurnLeft = 2, TurnRight = 3 };
const char* action_name(Action action);

// An 8-bit RGB image, row-major, 3 bytes a pixel.
struct Image {
  int width = 0;
  int height = 0;
  std::vector<uint8_t> rgb;
};

// Metric depth in metres, row-major; 0, NaN or beyond the sensor range mean "no reading".
struct DepthImage {
  int width = 0;
  int height = 0;
  std::vector<float> metres;
};

// Pinhole intrinsics in pixels of the depth image.
struct Intrinsics {
  float fx = 0, fy = 0, cx = 0, cy = 0;
};

// Camera-to-world transform, row-major 4x4. World is y-up (Habitat); the camera looks along
// its -z axis with +x right and +y up (OpenGL convention, as Habitat's sensors).
struct Pose {
  float m[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
};

// What the robot (or a simulator) hands the driver at each step.
struct Observation {
  Image rgb;
  bool has_depth = false;
  DepthImage depth;
  bool has_pose = false;
  Pose camera_to_world;
  Intrinsics intrinsics;
};

// Runtime placement shared by the two models.
struct RuntimeOptions {
  int threads = 0;          // 0 = every CPU this process may run on (its affinity mask)
  int gpu_layers = 0;       // LLM layers offloaded to a GPU backend (when built with one)
  bool vision_gpu = false;  // run the vision tower on the GPU backend (when built with one)
  // CPU: let llama.cpp repack the weights it has faster kernels for (Q4_0, IQ4_NL, ...) into a
  // buffer of their own: faster matmuls. Were the file mapped, the pages read for the repack
  // would stay resident beside it (docs/benchmarking.md), hence weight_loading.
  bool repack_weights = true;
  // How the LLM's weights come into memory. automatic: read into memory when the CPU repacks
  // them (a mapped file's pages, read for the repack, would stay resident beside the repacked
  // copy), mapped otherwise (GPU layers, no repacking: the file pages are the only copy).
  enum class WeightLoading { automatic, mapped, read };
  WeightLoading weight_loading = WeightLoading::automatic;
};

// Phase timings of one call, milliseconds.
struct VisionTiming {
  double preprocess_ms = 0, compute_ms = 0;
};

// The vision GGUF: SigLIP tower up to its feature layer (no post-LayerNorm), mlp2x_gelu
// projector with exact erf GELU, then bilinear pooling of the g x g grid to ceil(g/2)^2 tokens.
class VisionEncoder {
 public:
  static std::unique_ptr<VisionEncoder> load(const std::string& path,
                                             const RuntimeOptions& options = {});
  virtual ~VisionEncoder() = default;

  virtual int image_size() const = 0;
  virtual int tokens_per_frame() const = 0;
  virtual int embedding_dim() const = 0;
  virtual int tower_width() const = 0;    // the tower's hidden size (SigLIP-so400m: 1152)
  virtual int feature_layer() const = 0;  // tower layers run; the projector reads the last one's
  // An RGB image of any size -> tokens_per_frame() x embedding_dim() floats, row-major. With
  // `tower_mean`, also the mean over patches of the tower's feature-layer output (before the
  // projector): tower_width() floats, from the same graph. With `tower_features`, the hidden
  // state entering tower layer `features_layer` (Hugging Face's hidden_states[features_layer]:
  // 0 = the patch and position embeddings; -1 = the feature layer's, i.e. the tower's output,
  // the projector's input): patches x tower_width() floats, patches row-major over the patch
  // grid (what a trainer of the projector and the last tower layers needs). A call that asks
  // for another layer than the previous one rebuilds the graph once.
  virtual std::vector<float> encode(const Image& image, VisionTiming* timing = nullptr,
                                    std::vector<float>* tower_mean = nullptr,
                                    std::vector<float>* tower_features = nullptr,
                                    int features_layer = -1) = 0;
};

// One piece of an LLM prompt: text (special tokens such as <|im_start|> are parsed) or a
// block of embedding rows (an image's tokens). Rows of a segment marked `tap` are returned
// from every tap layer by LanguageModel::append.
struct Segment {
  std::string text;
  std::vector<int32_t> tokens;    // already-tokenized text (used instead of `text` when set)
  std::vector<float> embeddings;  // rows x embedding_dim, empty for text
  bool tap = false;

  static Segment from_text(std::string text);
  static Segment from_tokens(std::vector<int32_t> tokens);
  static Segment from_embeddings(std::vector<float> rows, bool tap = false);
  bool is_text() const { return embeddings.empty(); }
};

struct PrefillResult {
  int tokens = 0;  // positions added
  double ms = 0;
  double tap_ms = 0;  // of `ms`, spent copying tapped rows out of the graph
  // One entry per LanguageModel::tap_layers(), in that order: tapped rows x embedding_dim
  // (HF hidden_states[layer]).
  std::vector<std::vector<float>> tapped;
  int tapped_rows = 0;
};

struct Generation {
  std::vector<int32_t> tokens;  // generated, stop token included when one was produced
  std::string text;
  int decode_steps = 0;  // sequential forward passes spent on generation
  double decode_ms = 0;
};

// Which positions of a LanguageModel::append keep logits: `count` of them, ending `skip_last`
// positions before the end. A drafted continuation verified in the same pass needs the rows
// before its tokens, not the one after its last token.
struct LogitRows {
  int count = 1;
  int skip_last = 0;
};

// The LLM GGUF on llama.cpp: one KV cache per sequence (one unless Options::sequences says
// more), which the caller manages by position.
class LanguageModel {
 public:
  struct Options {
    int context = 4096;  // KV cache size in tokens
    // Positions per forward pass. 256 keeps every segment of the tiny models within one pass
    // and lets the pipelined driver interrupt a mid-size window prefix at a finer grain.
    int batch = 256;
    // HF hidden_states indices to tap (each 1..n_layer-1, distinct); empty = none. A Driver
    // that runs a stop head needs the head's StopHead::tap_layer() among them.
    std::vector<int> tap_layers;
    // F32 KV cache and no flash attention (whose CPU kernel rounds to F16): for parity checks.
    bool exact_attention = false;
    // Sequences, each with a cache of `context` positions of its own (so the KV memory grows
    // with them). What a sequence holds never changes what another computes: its logits are
    // bit-identical to a one-sequence model's. The pipelined driver needs 2.
    int sequences = 1;
  };
  static std::unique_ptr<LanguageModel> load(const std::string& path, const Options& options,
                                             const RuntimeOptions& runtime = {});
  virtual ~LanguageModel() = default;

  virtual int embedding_dim() const = 0;
  virtual int layer_count() const = 0;
  virtual int context_size() const = 0;
  virtual const std::vector<int>& tap_layers() const = 0;
  virtual std::vector<int32_t> tokenize(const std::string& text) const = 0;
  // The token embedding rows (token_embd, dequantized) of `tokens`: size x embedding_dim.
  virtual std::vector<float> embed_tokens(const std::vector<int32_t>& tokens) const = 0;
  virtual std::string detokenize(const std::vector<int32_t>& tokens) const = 0;

  // Positions per forward pass: an append is decoded segment by segment, each in runs of this
  // many from the segment's start.
  virtual int batch_size() const = 0;
  virtual int sequence_count() const = 0;
  // position, truncate, append, append_tokens and generate act on this sequence from now on
  // (0 at first); the logits are those of the last append or decode, whichever its sequence.
  virtual void use_sequence(int sequence) = 0;
  virtual int sequence() const = 0;
  virtual int position() const = 0;
  // Forgets every position >= `position` (the whole sequence for 0).
  virtual void truncate(int position) = 0;
  // Appends segments at the current position, all or nothing.
  virtual PrefillResult append(const std::vector<Segment>& segments, LogitRows rows = {}) = 0;
  virtual PrefillResult append_tokens(const std::vector<int32_t>& tokens) = 0;
  // Greedy decoding from the current logits until a stop token or max_tokens. Every generated
  // token but a final stop token is in the cache afterwards: append that one with what follows.
  virtual Generation generate(int max_tokens, const std::vector<int32_t>& stop_tokens) = 0;
  // Argmax of the last kept logit row, and the row itself (vocabulary size).
  virtual int32_t greedy_token() const = 0;
  virtual std::vector<float> logits() const = 0;
  // The kept logit rows of the last append or decode step, oldest first; logits() and
  // greedy_token() read the last of them.
  virtual int logit_row_count() const = 0;
  virtual const float* logit_row(int index) const = 0;
  virtual int vocab_size() const = 0;
  // Later logit rows hold values for these tokens only, -infinity for the rest, and on the CPU
  // llama.cpp's output head is skipped: the model multiplies by these rows of it alone, with
  // ggml's own kernels. Empty (the default): the whole vocabulary, from llama.cpp's head.
  virtual void restrict_logits(const std::vector<int32_t>& tokens) = 0;
  // While `interrupted` returns true (it is asked between the graph's operations, from a
  // computing thread), append, append_tokens and generate stop and throw Interrupted, leaving
  // the sequence as it was before the call. Empty (the default): never.
  virtual void set_interrupt(std::function<bool()> interrupted) = 0;

  // The cache's contents (every sequence's keys, values and position) as opaque bytes, and
  // putting them back, so that several drivers can take turns on one model (edgevln serve):
  // restoring leaves every sequence exactly as it was saved. Logits and the sequence in use are
  // not included: append something before reading them. Restoring an empty state empties the
  // cache.
  virtual std::vector<uint8_t> save_context() const = 0;
  virtual void restore_context(const std::vector<uint8_t>& state) = 0;
};

// Voxel-based spatial pruning of re-injected memory tokens (described in StreamVLN's paper, not
// in its public code; the EdgeVLN paper's rule). Defaults are EdgeVLN's, documented in
// docs/pruning.md.
struct PruneOptions {
  bool enabled = true;              // needs depth, pose and intrinsics; otherwise a no-op
  float voxel_size_m = 0.25f;       // edge of a cubic voxel
  int bucket_steps = 16;            // K: temporal bucket p = floor(step / K)
  float min_kept_fraction = 0.25f;  // θ: a memory frame keeping less than this is dropped
  float max_depth_m = 10.0f;        // readings beyond count as invalid
};

struct PruneStats {
  int tokens_in = 0, tokens_kept = 0;
  int frames_in = 0, frames_dropped = 0;
};

// A stop verifier (docs/stop-heads.md): it reads what the backbone already computed for a
// model call, no extra forward pass, and returns a rank r_t in [0, 1] that the goal is near
// and in sight; its trigger turns a peak of the rank that has turned over into a STOP. The
// kinds are the EdgeVLN paper's seven candidates: MLPs over the pooled vision features (MSE or
// asymmetric MSE), over vision and instruction (concatenated or FiLM), over an LLM hidden
// state, and LATTE, a causal transformer over the episode's decisions. FP32 on the CPU.
struct StopTrigger {
  float threshold = 0.5f;  // STOP once the running maximum m_t of the rank exceeds this
  float margin = 0.15f;    // ... and the rank r_t <= m_t - margin
  int min_steps = 0;       // ... and at least this many decisions were ranked
};

// What one model call hands a stop head; a head reads only what its kind needs.
struct StopHeadInputs {
  const float* hidden = nullptr;       // mean of the current frame's rows at tap_layer()
  const float* vision = nullptr;       // the current frame's VisionEncoder tower mean
  const float* instruction = nullptr;  // mean token embedding of the instruction
};

class StopHead {
 public:
  // One episode's state (LATTE's buffer of decisions); ranks decisions in order.
  class Episode {
   public:
    virtual ~Episode() = default;
    virtual float rank(const StopHeadInputs& inputs) = 0;
  };

  // Reads and validates an edgevln.stop_head GGUF (docs/file-formats.md).
  static std::unique_ptr<StopHead> load(const std::string& path);
  virtual ~StopHead() = default;

  virtual const std::string& path() const = 0;
  virtual std::string kind()
      const = 0;  // "mlp-vision", "mlp-concat", "mlp-film", "mlp-hidden", "latte"
  virtual int tap_layer() const = 0;     // HF hidden_states index read; -1 = none
  virtual int hidden_width() const = 0;  // 0 where not read
  virtual int vision_width() const = 0;
  virtual int instruction_width() const = 0;
  virtual const StopTrigger& trigger() const = 0;
  // Throws naming the head file and field where a width or the tap layer does not fit.
  virtual void check_backbone(const VisionEncoder& vision, const LanguageModel& llm) const = 0;
  virtual std::unique_ptr<Episode> begin_episode() const = 0;
};

struct DriverOptions {
  enum class Strategy {
    Faithful,  // StreamVLN's own loop: re-encode memory images, full prefill, token-by-token decode
    Fast,      // cached embeddings, prefix reuse, drafted chunk verified in one batch; same actions

    // The faithful strategy's cache, bit for bit, at the fast one's time to action: what can be
    // done before a model call is done on a thread of the driver's own while the robot
    // executes its chunk. Memory frames are encoded as they arrive; the next window's prefix
    // (system prompt, instruction, memory frames) is prefilled on the LLM's second sequence
    // (LanguageModel::Options::sequences = 2), in the faithful strategy's forward passes, as
    // its frames become final; an answer taken from a verified draft is decoded again token by
    // token. A call interrupts background work rather than waiting for it (`timings.wait_ms`).
    Pipelined,
  };
  Strategy strategy = Strategy::Fast;
  // Fast and pipelined: a call whose decision margin (StepResult::decision_margin) falls below
  // this bound is redone the way the faithful strategy computes it, so that rounding cannot
  // make the strategies part. Fast: its cache is rebuilt from the window's turns and its answer
  // decoded token by token, and the rest of its window is computed that way. Pipelined: its
  // cache is the faithful one already, so only the answer is decoded again. Negative: calibrated
  // when the driver is created, from the measured difference between batched and single-row logits
  // on a probe turn (options() then holds the bound); each episode raises it to what its redos
  // measure. 0: never redo.
  float redo_margin = -1.0f;
  int window_steps =
      32;  // num_frames: the KV cache is dropped when the step index reaches a multiple
  int memory_frames = 8;    // num_history
  int max_new_tokens = 24;  // generation limit per model call
  // Also report the current frame's tower mean (StepResult::vision_feature) at model calls; a
  // stop head that reads vision features gets them whatever this says.
  bool vision_features = false;
  // Replaces the stop head file's trigger (edgevln.stop_head.trigger.*) when set.
  std::optional<StopTrigger> stop_trigger;
  // Restrict greedy decoding to StreamVLN's answer grammar: "<|im_start|>assistant\n",
  // min..max action tokens, "<|im_end|>". Off = plain greedy over the whole vocabulary.
  // A trained StreamVLN always answers 4 actions; min = max = 4 makes random weights do so.
  bool constrain_to_actions = false;
  int min_chunk_actions = 1;
  int max_chunk_actions = 6;
  // With constrain_to_actions: compute the 5 logits the grammar can choose (4 actions and
  // <|im_end|>) instead of llama.cpp's full output head (LanguageModel::restrict_logits).
  bool restricted_head = true;
  // The phrase before the current image: "you can see " unless chosen at random (seeded) among
  // StreamVLN's evaluation phrases.
  bool random_image_phrase = false;
  uint64_t phrase_seed = 0;
  PruneOptions prune;
};

// "faithful", "fast", "pipelined"; strategy_from_name throws naming the expected words.
const char* strategy_name(DriverOptions::Strategy strategy);
DriverOptions::Strategy strategy_from_name(const std::string& name);

// `base` with the decoding an LLM file was trained with: its edgevln.driver.* keys (answer
// grammar, chunk lengths; written by `edgevln train-backbone`) replace those fields, the rest of
// `base` stays, as do the fields whose key the file lacks. Throws naming the file and key where
// a value is out of range.
DriverOptions trained_driver_options(const std::string& llm_path, DriverOptions base = {});

// total_ms is the step's wall time: from the frame handed to step() to the action returned,
// the time to action. The pipelined strategy also reports the background work that ended
// since the previous step (background_ms, not part of total_ms) and how long a call waited for
// a running job to stop (wait_ms, part of total_ms); redo_ms is the faithful redo of a close
// decision.
struct StepTimings {
  double vision_ms = 0, prefill_ms = 0, decode_ms = 0, prune_ms = 0, tap_ms = 0, stop_head_ms = 0,
         total_ms = 0, redo_ms = 0, wait_ms = 0, background_ms = 0;
};

struct StepResult {
  int step = 0;  // index of this step in the episode
  Action action = Action::Stop;
  bool generated = false;                       // a model call ran at this step
  bool window_start = false;                    // ... and it began a window (memory re-injected)
  std::vector<Action> chunk;                    // the parsed chunk of that call
  std::string text;                             // its generated text
  int frames_encoded = 0;                       // vision tower runs at this step
  int prefill_tokens = 0;                       // positions appended to the KV cache by the call
  int decode_steps = 0;                         // sequential forward passes after the prefill
  int drafted_tokens = 0, accepted_tokens = 0;  // fast strategy's verified draft
  // The call's closest greedy decision: the smallest lead of a chosen token's logit over the
  // best other allowed token (infinite when the grammar left no choice). Near 0, rounding can
  // flip the choice.
  float decision_margin = std::numeric_limits<float>::infinity();
  // The answer was computed the faithful strategy's way because of DriverOptions::redo_margin:
  // the call's decision margin fell below it (the answer, margin and features are then the
  // redo's; the counters above and prefill/decode timings stay the first attempt's), or an
  // earlier call of the window was redone, after which the window stays faithful (the counters
  // are then the faithful computation's).
  bool redone = false;
  PruneStats prune;
  StepTimings timings;
  // At a model call, per LanguageModel::tap_layers(): the mean of the current frame's tapped
  // rows (embedding_dim floats).
  std::vector<std::vector<float>> features;
  // At a model call with DriverOptions::vision_features or a head that reads them: the current
  // frame's VisionEncoder tower mean.
  std::vector<float> vision_feature;
  // At a model call with a stop head: its rank r_t in [0, 1]; NaN otherwise.
  float stop_rank = std::numeric_limits<float>::quiet_NaN();
  // The head's trigger fired at this call: the step returns STOP instead of the chunk's first
  // action (`chunk` still holds what the backbone answered).
  bool stop_head_fired = false;
};

// Memory the driver holds for an episode, reported so it can be bounded.
struct DriverMemory {
  size_t cached_embedding_bytes = 0, cached_image_bytes = 0, frames = 0;
  size_t redo_log_bytes = 0;  // the window's image rows, kept for a faithful redo
  // Pipelined: the pruned memory rows of the window prefix built in the background (held until
  // the next one begins).
  size_t prefix_rows_bytes = 0;
};

// Drives one episode at a time: observations in, one action per step out (StreamVLN's turn
// protocol, docs/driver.md).
class Driver {
 public:
  // The models (and the stop head, when given) must outlive the driver; the LLM context must
  // hold a whole window. With a stop head the LLM must tap the head's layer; the head then
  // ranks every model call and its trigger may end the episode with a STOP (the backbone's
  // own STOP still stops).
  static std::unique_ptr<Driver> create(VisionEncoder& vision, LanguageModel& llm,
                                        const DriverOptions& options = {},
                                        const StopHead* stop_head = nullptr);
  virtual ~Driver() = default;
  virtual void reset(const std::string& instruction) = 0;
  virtual StepResult step(const Observation& observation) = 0;
  virtual DriverMemory memory() const = 0;
  virtual const DriverOptions& options() const = 0;
  // Pipelined strategy: pause_background() returns once no background job runs and holds the
  // later ones back until resume_background(), so that another user can have the models (edgevln
  // serve, before it swaps the LLM's cache to another session). A step() in between runs its
  // call without background work. Other strategies: no-ops.
  virtual void pause_background() = 0;
  virtual void resume_background() = 0;
  // Pipelined strategy: returns once the background work queued so far is done, as it would be
  // behind a chunk that takes the robot long enough (tests, and benches of the best case); while
  // pause_background() holds, once no job runs, the queued ones left. Other strategies: a no-op.
  virtual void finish_background() = 0;
};

}  // namespace edgevln
