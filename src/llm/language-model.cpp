// The LLM GGUF on llama.cpp. The hidden-state tap rides on llama.cpp's eval callback, so the
// tapped rows come from the very forward pass that fills the KV cache.
#include <edgevln/edgevln.h>

#include "common/elapsed.h"

#include <algorithm>
#include <cstring>
#include <limits>
#include <memory>

#include "common/backend-log.h"
#include "common/thread-count.h"
#include "llama.h"
#include "llm/restricted-head.h"
#include "model/backbone-format.h"
#include "model/gguf-file.h"

namespace edgevln {

Segment Segment::from_text(std::string text) {
  Segment segment;
  segment.text = std::move(text);
  return segment;
}

Segment Segment::from_tokens(std::vector<int32_t> tokens) {
  Segment segment;
  segment.tokens = std::move(tokens);
  return segment;
}

Segment Segment::from_embeddings(std::vector<float> rows, bool tap) {
  Segment segment;
  segment.embeddings = std::move(rows);
  segment.tap = tap;
  return segment;
}

}  // namespace edgevln

namespace edgevln::llm {

namespace {

constexpr int kMaxSequences = 4;

// State the eval callback reads: which tensors to copy and which rows of this ubatch, and
// whether to take the final-norm rows and stop before llama.cpp's output head.
struct Tap {
  std::vector<std::string> tensor_names;             // "l_out-N", one per tap layer
  std::vector<int> rows;                             // rows of the current ubatch to copy
  std::vector<std::vector<float>>* sinks = nullptr;  // one per tensor name
  int n_embd = 0;
  double ms = 0;
  std::vector<float>* head_input = nullptr;  // set: copy "result_norm" here, skip the head
};

bool tap_callback(ggml_tensor* t, bool ask, void* user_data) {
  auto* tap = static_cast<Tap*>(user_data);
  if (tap->head_input && std::strcmp(t->name, "result_norm") == 0) {
    if (ask) return true;
    tap->head_input->resize(static_cast<size_t>(ggml_nelements(t)));
    ggml_backend_tensor_get(t, tap->head_input->data(), 0, ggml_nbytes(t));
    return false;  // the rest of the graph is the output head: not computed
  }
  if (tap->rows.empty()) return false;
  const auto name = std::find(tap->tensor_names.begin(), tap->tensor_names.end(), t->name);
  if (name == tap->tensor_names.end()) return false;
  if (ask) return true;
  const auto start = Clock::now();
  std::vector<float>& sink = (*tap->sinks)[static_cast<size_t>(name - tap->tensor_names.begin())];
  const size_t row_bytes = static_cast<size_t>(tap->n_embd) * sizeof(float);
  for (int row : tap->rows) {
    const size_t at = sink.size();
    sink.resize(at + static_cast<size_t>(tap->n_embd));
    ggml_backend_tensor_get(t, sink.data() + at, static_cast<size_t>(row) * t->nb[1], row_bytes);
  }
  tap->ms += ms_since(start);
  return true;
}

class LlamaLanguageModel final : public LanguageModel {
 public:
  LlamaLanguageModel(const std::string& path, const Options& options,
                     const RuntimeOptions& runtime);
  ~LlamaLanguageModel() override;

  int embedding_dim() const override { return n_embd_; }
  int layer_count() const override { return n_layer_; }
  int context_size() const override { return n_ctx_; }
  const std::vector<int>& tap_layers() const override { return tap_layers_; }
  std::vector<int32_t> tokenize(const std::string& text) const override;
  std::vector<float> embed_tokens(const std::vector<int32_t>& tokens) const override;
  std::string detokenize(const std::vector<int32_t>& tokens) const override;
  int batch_size() const override { return n_batch_; }
  int sequence_count() const override { return static_cast<int>(positions_.size()); }
  void use_sequence(int sequence) override;
  int sequence() const override { return sequence_; }
  int position() const override { return positions_[static_cast<size_t>(sequence_)]; }
  void truncate(int position) override;
  PrefillResult append(const std::vector<Segment>& segments, LogitRows rows) override;
  PrefillResult append_tokens(const std::vector<int32_t>& tokens) override;
  Generation generate(int max_tokens, const std::vector<int32_t>& stop_tokens) override;
  int32_t greedy_token() const override;
  std::vector<float> logits() const override;
  int logit_row_count() const override { return static_cast<int>(logit_rows_.size() / n_vocab_); }
  const float* logit_row(int index) const override;
  int vocab_size() const override { return static_cast<int>(n_vocab_); }
  void restrict_logits(const std::vector<int32_t>& tokens) override;
  void set_interrupt(std::function<bool()> interrupted) override {
    interrupted_ = std::move(interrupted);
  }
  std::vector<uint8_t> save_context() const override;
  void restore_context(const std::vector<uint8_t>& state) override;

 private:
  // One piece of the sequence being appended: token ids or embedding rows.
  struct Piece {
    const int32_t* tokens = nullptr;
    const float* embeddings = nullptr;
    int count = 0;
    bool tap = false;
  };
  PrefillResult append_pieces(const std::vector<Piece>& pieces, LogitRows rows);
  void require_room(int count) const;
  int& cursor() { return positions_[static_cast<size_t>(sequence_)]; }
  // One llama_decode of at most n_batch rows; logits are kept for rows in
  // [logits_from, logits_end), and the rows in `tap_rows` (indices into this chunk) are tapped.
  void decode_chunk(const int32_t* tokens, const float* embeddings, int count, int logits_from,
                    int logits_end, const std::vector<int>& tap_rows, PrefillResult* result);

  std::string path_;
  llama_model* model_ = nullptr;
  llama_context* ctx_ = nullptr;
  const llama_vocab* vocab_ = nullptr;
  int n_embd_ = 0, n_layer_ = 0, n_ctx_ = 0, n_batch_ = 0;
  std::vector<int> positions_;  // per sequence
  int sequence_ = 0;
  std::function<bool()> interrupted_;  // llama.cpp's abort callback asks it
  size_t n_vocab_ = 0;
  std::vector<int> tap_layers_;
  // embed_tokens' reader, opened on first use
  mutable std::unique_ptr<model::GgufFile> table_file_;
  std::vector<float> logit_rows_;  // kept rows of the last decode, n_vocab_ each
  Tap tap_;
  bool head_on_cpu_ = true;
  bool repack_weights_ = true;
  std::vector<int32_t> logit_tokens_;  // restrict_logits' set; empty = the whole vocabulary
  // Computes logit_tokens_' values on the CPU; null while the full head must run (on a GPU, or
  // a head with a bias), whose rows are then masked to logit_tokens_.
  std::unique_ptr<RestrictedHead> restricted_head_;
  std::vector<float> head_input_;  // final-norm rows of the last decode, for restricted_head_
};

LlamaLanguageModel::LlamaLanguageModel(const std::string& path, const Options& options,
                                       const RuntimeOptions& runtime)
    : path_(path) {
  install_backend_log_filter();
  uint32_t n_layer = 0;
  uint32_t n_ctx_train = 0;
  {
    model::GgufFile file(path);  // clear errors before llama.cpp sees the file
    const model::LlmConfig config = model::read_llm_config(file);
    n_layer = config.n_layer;
    n_ctx_train = config.n_ctx_train;
  }
  for (size_t i = 0; i < options.tap_layers.size(); ++i) {
    const int layer = options.tap_layers[i];
    if (layer < 1 || layer > static_cast<int>(n_layer) - 1)
      throw Error(path + ": tap layer " + std::to_string(layer) + " is out of range: expected 1.." +
                  std::to_string(static_cast<int>(n_layer) - 1) +
                  " (Hugging Face hidden_states index; the last layer's rows are trimmed)");
    if (std::find(options.tap_layers.begin(), options.tap_layers.begin() + i, layer) !=
        options.tap_layers.begin() + i)
      throw Error(path + ": tap layer " + std::to_string(layer) + " is asked for twice");
  }
  tap_layers_ = options.tap_layers;
  if (options.context < 16 || options.batch < 1)
    throw Error("language model: context must be >= 16 tokens and batch >= 1");
  if (options.sequences < 1 || options.sequences > kMaxSequences)
    throw Error("language model: sequences " + std::to_string(options.sequences) +
                ", expected 1.." + std::to_string(kMaxSequences));
  // Beyond it RoPE runs past what the model was trained on, and a huge value would only stall
  // in the KV cache's allocation.
  if (static_cast<uint32_t>(options.context) > n_ctx_train)
    throw Error(path + ": --context " + std::to_string(options.context) +
                " exceeds the model's trained context, qwen2.context_length = " +
                std::to_string(n_ctx_train));
  const int threads = resolve_thread_count(runtime.threads);  // refused before anything is held
  llama_model_params mp = llama_model_default_params();
  mp.n_gpu_layers = runtime.gpu_layers;
  mp.use_extra_bufts = runtime.repack_weights;
  using Loading = RuntimeOptions::WeightLoading;
  const bool read = runtime.weight_loading == Loading::read ||
                    (runtime.weight_loading == Loading::automatic && runtime.repack_weights &&
                     runtime.gpu_layers == 0);
  // Otherwise llama.cpp's own choice: it maps unless a device cannot use a mapped file.
  mp.load_mode = read                                        ? LLAMA_LOAD_MODE_NONE
                 : runtime.weight_loading == Loading::mapped ? LLAMA_LOAD_MODE_MMAP
                                                             : LLAMA_LOAD_MODE_AUTO;
  model_ = llama_model_load_from_file(path.c_str(), mp);
  if (!model_) throw Error(path + ": llama.cpp could not load the model");
  vocab_ = llama_model_get_vocab(model_);
  n_embd_ = llama_model_n_embd(model_);
  n_layer_ = llama_model_n_layer(model_);
  n_vocab_ = static_cast<size_t>(llama_vocab_n_tokens(vocab_));

  llama_context_params cp = llama_context_default_params();
  n_ctx_ = options.context;
  n_batch_ = std::min(options.batch, options.context);
  positions_.assign(static_cast<size_t>(options.sequences), 0);
  // A cache of its own per sequence (llama.cpp's non-unified streams), so that none attends
  // over, or is placed among, another's cells.
  cp.n_ctx = static_cast<uint32_t>(n_ctx_ * options.sequences);
  cp.kv_unified = false;
  cp.n_batch = static_cast<uint32_t>(n_batch_);
  cp.n_ubatch = static_cast<uint32_t>(n_batch_);  // one ubatch per decode: tap rows stay put
  cp.n_seq_max = static_cast<uint32_t>(options.sequences);
  cp.n_threads = threads;
  cp.n_threads_batch = threads;
  cp.no_perf = true;
  if (options.exact_attention) {
    cp.type_k = GGML_TYPE_F32;
    cp.type_v = GGML_TYPE_F32;
    cp.flash_attn_type = LLAMA_FLASH_ATTN_TYPE_DISABLED;
  }
  // llama.cpp offloads the output layer first: with any GPU layers at all (-1 = all).
  head_on_cpu_ = runtime.gpu_layers == 0 || !llama_supports_gpu_offload();
  repack_weights_ = runtime.repack_weights;
  tap_.n_embd = n_embd_;
  for (int layer : tap_layers_) tap_.tensor_names.push_back("l_out-" + std::to_string(layer - 1));
  // The callback makes the scheduler wait after each split: only where it has work to do.
  if (!tap_layers_.empty() || head_on_cpu_) {
    cp.cb_eval = tap_callback;
    cp.cb_eval_user_data = &tap_;
  }
  ctx_ = llama_init_from_model(model_, cp);
  if (!ctx_) {
    llama_model_free(model_);
    throw Error(path + ": llama.cpp could not create a context of " + std::to_string(n_ctx_) +
                " tokens");
  }
  llama_set_abort_callback(
      ctx_,
      [](void* self) {
        // Asked on the thread that called llama_decode (ggml's thread 0), which logs the abort.
        const auto& interrupted = static_cast<LlamaLanguageModel*>(self)->interrupted_;
        const bool stop = interrupted && interrupted();
        if (stop) quiet_backend_errors(true);
        return stop;
      },
      this);
}

LlamaLanguageModel::~LlamaLanguageModel() {
  if (ctx_) llama_free(ctx_);
  if (model_) llama_model_free(model_);
}

std::vector<int32_t> LlamaLanguageModel::tokenize(const std::string& text) const {
  const int32_t length = static_cast<int32_t>(text.size());
  std::vector<int32_t> tokens(text.size() + 8);
  int32_t n = llama_tokenize(vocab_, text.data(), length, tokens.data(),
                             static_cast<int32_t>(tokens.size()), false, true);
  if (n < 0) {
    tokens.resize(static_cast<size_t>(-n));
    n = llama_tokenize(vocab_, text.data(), length, tokens.data(),
                       static_cast<int32_t>(tokens.size()), false, true);
  }
  if (n < 0)
    throw Error(path_ + ": cannot tokenize text of " + std::to_string(text.size()) + " bytes");
  tokens.resize(static_cast<size_t>(n));
  return tokens;
}

std::string LlamaLanguageModel::detokenize(const std::vector<int32_t>& tokens) const {
  std::string text;
  char buffer[256];
  for (int32_t token : tokens) {
    const int32_t n = llama_token_to_piece(vocab_, token, buffer, sizeof(buffer), 0, true);
    if (n > 0) text.append(buffer, static_cast<size_t>(n));
  }
  return text;
}

std::vector<float> LlamaLanguageModel::embed_tokens(const std::vector<int32_t>& tokens) const {
  if (!table_file_) table_file_ = std::make_unique<model::GgufFile>(path_);
  const model::GgufFile& file = *table_file_;
  const model::TensorInfo* found = file.find_tensor("token_embd.weight");
  if (!found || found->shape.size() != 2 || found->shape[0] != n_embd_)
    throw Error(path_ + ": token_embd.weight: expected a matrix of rows of " +
                std::to_string(n_embd_) + " floats");
  const model::TensorInfo& table = *found;
  const auto* traits = ggml_get_type_traits(table.type);
  if (!traits->to_float && table.type != GGML_TYPE_F32)
    throw Error(path_ + ": token_embd.weight: type " + ggml_type_name(table.type) +
                " cannot be dequantized");
  const size_t row_bytes = ggml_row_size(table.type, n_embd_);
  std::vector<uint8_t> row(row_bytes);
  std::vector<float> rows(tokens.size() * static_cast<size_t>(n_embd_));
  for (size_t i = 0; i < tokens.size(); ++i) {
    if (tokens[i] < 0 || tokens[i] >= table.shape[1])
      throw Error("language model: token " + std::to_string(tokens[i]) +
                  " is outside token_embd.weight's " + std::to_string(table.shape[1]) + " rows");
    file.read_tensor_bytes(table, static_cast<uint64_t>(tokens[i]) * row_bytes, row_bytes,
                           row.data());
    float* out = rows.data() + i * static_cast<size_t>(n_embd_);
    if (table.type == GGML_TYPE_F32)
      std::memcpy(out, row.data(), row_bytes);
    else
      traits->to_float(row.data(), out, n_embd_);
  }
  return rows;
}

void LlamaLanguageModel::use_sequence(int sequence) {
  if (sequence < 0 || sequence >= sequence_count())
    throw Error("language model: sequence " + std::to_string(sequence) + ", expected 0.." +
                std::to_string(sequence_count() - 1) + " (LanguageModel::Options::sequences)");
  sequence_ = sequence;
}

void LlamaLanguageModel::truncate(int position) {
  if (position < 0 || position > cursor())
    throw Error("language model: cannot truncate to position " + std::to_string(position) +
                " (context holds " + std::to_string(cursor()) + ")");
  if (position == 0 && sequence_count() == 1) {
    llama_memory_clear(llama_get_memory(ctx_), true);
  } else if (!llama_memory_seq_rm(llama_get_memory(ctx_), sequence_, position, -1)) {
    throw Error("language model: llama.cpp refused to drop positions from " +
                std::to_string(position));
  }
  cursor() = position;
  logit_rows_.clear();
}

void put_le(std::vector<uint8_t>& out, uint64_t value, int bytes) {
  for (int i = 0; i < bytes; ++i) out.push_back(static_cast<uint8_t>(value >> (8 * i)));
}

bool get_le(const std::vector<uint8_t>& in, size_t& at, int bytes, uint64_t& value) {
  if (in.size() - at < static_cast<size_t>(bytes)) return false;
  value = 0;
  for (int i = 0; i < bytes; ++i) value |= static_cast<uint64_t>(in[at++]) << (8 * i);
  return true;
}

// Layout, little-endian: the sequence count (4 bytes), then per sequence its position
// (4 bytes), the size of llama.cpp's state of it (8 bytes) and that state.
std::vector<uint8_t> LlamaLanguageModel::save_context() const {
  std::vector<uint8_t> state;
  put_le(state, positions_.size(), 4);
  for (int s = 0; s < sequence_count(); ++s) {
    const size_t size = llama_state_seq_get_size(ctx_, s);
    put_le(state, static_cast<uint64_t>(positions_[static_cast<size_t>(s)]), 4);
    put_le(state, size, 8);
    const size_t at = state.size();
    state.resize(at + size);
    if (llama_state_seq_get_data(ctx_, state.data() + at, size, s) != size)
      throw Error("language model: llama.cpp could not save the context of sequence " +
                  std::to_string(s) + " (" + std::to_string(size) + " bytes)");
  }
  return state;
}

void LlamaLanguageModel::restore_context(const std::vector<uint8_t>& state) {
  llama_memory_clear(llama_get_memory(ctx_), true);
  std::fill(positions_.begin(), positions_.end(), 0);
  logit_rows_.clear();
  if (state.empty()) return;
  std::vector<int> positions(positions_.size(), 0);
  size_t at = 0;
  uint64_t count = 0;
  bool restored = get_le(state, at, 4, count) && count == positions.size();
  for (size_t s = 0; s < positions.size() && restored; ++s) {
    uint64_t position = 0, size = 0;
    restored = get_le(state, at, 4, position) && get_le(state, at, 8, size) &&
               position <= static_cast<uint64_t>(n_ctx_) && size <= state.size() - at &&
               (size == 0 || llama_state_seq_set_data(ctx_, state.data() + at, size,
                                                      static_cast<llama_seq_id>(s)) == size);
    positions[s] = static_cast<int>(position);
    at += size;
  }
  restored = restored && at == state.size();
  if (!restored) {
    llama_memory_clear(llama_get_memory(ctx_), true);
    throw Error("language model: cannot restore a context of " + std::to_string(state.size()) +
                " bytes: it was not saved by save_context() of this model");
  }
  positions_ = positions;
}

void LlamaLanguageModel::require_room(int count) const {
  if (position() + count > n_ctx_)
    throw Error("language model: context full: " + std::to_string(position()) + " + " +
                std::to_string(count) + " tokens exceed the " + std::to_string(n_ctx_) +
                "-token KV cache (raise --context)");
}

void LlamaLanguageModel::decode_chunk(const int32_t* tokens, const float* embeddings, int count,
                                      int logits_from, int logits_end,
                                      const std::vector<int>& tap_rows, PrefillResult* result) {
  require_room(count);
  llama_batch batch = llama_batch_init(count, embeddings ? n_embd_ : 0, 1);
  batch.n_tokens = count;
  for (int i = 0; i < count; ++i) {
    if (embeddings) {
      std::memcpy(batch.embd + static_cast<size_t>(i) * n_embd_,
                  embeddings + static_cast<size_t>(i) * n_embd_, sizeof(float) * n_embd_);
    } else {
      batch.token[i] = tokens[i];
    }
    batch.pos[i] = cursor() + i;
    batch.n_seq_id[i] = 1;
    batch.seq_id[i][0] = sequence_;
    batch.logits[i] = i >= logits_from && i < logits_end;
  }
  const int first_kept = std::max(logits_from, 0), end_kept = std::min(logits_end, count);
  const int kept = std::max(end_kept - first_kept, 0);
  tap_.rows = tap_rows;
  tap_.sinks = &result->tapped;
  tap_.head_input = restricted_head_ && kept > 0 ? &head_input_ : nullptr;
  head_input_.clear();
  head_input_.reserve(static_cast<size_t>(kept) * static_cast<size_t>(n_embd_));
  const int status = llama_decode(ctx_, batch);
  quiet_backend_errors(false);
  tap_.rows.clear();
  tap_.head_input = nullptr;
  llama_batch_free(batch);
  // llama.cpp has removed an aborted batch's positions: the sequence is as it was.
  if (status == 2) throw Interrupted("language model: interrupted");
  if (status != 0)
    throw Error("language model: llama_decode failed with status " + std::to_string(status));
  cursor() += count;
  result->tokens += count;
  result->tapped_rows += static_cast<int>(tap_rows.size());
  if (kept == 0) return;
  if (restricted_head_ &&
      head_input_.size() != static_cast<size_t>(kept) * static_cast<size_t>(n_embd_))
    throw Error("language model: the final norm held " + std::to_string(head_input_.size()) +
                " floats, expected " + std::to_string(kept) + " rows of " +
                std::to_string(n_embd_));
  // Written in place; a failure leaves the kept rows as they were.
  const size_t at = logit_rows_.size();
  logit_rows_.resize(at + static_cast<size_t>(kept) * n_vocab_);
  float* rows = logit_rows_.data() + at;
  if (restricted_head_) {
    try {
      restricted_head_->logits(head_input_.data(), kept, rows);
    } catch (...) {
      logit_rows_.resize(at);
      throw;
    }
    return;
  }
  for (int i = 0; i < kept; ++i) {
    const float* row = llama_get_logits_ith(ctx_, first_kept + i);
    float* dst = rows + static_cast<size_t>(i) * n_vocab_;
    if (logit_tokens_.empty()) {
      std::copy(row, row + n_vocab_, dst);
    } else {  // the full head ran: keep the chosen tokens, as the restricted head does
      std::fill(dst, dst + n_vocab_, -std::numeric_limits<float>::infinity());
      for (int32_t t : logit_tokens_) dst[t] = row[t];
    }
  }
}

void LlamaLanguageModel::restrict_logits(const std::vector<int32_t>& tokens) {
  if (tokens == logit_tokens_) return;  // serve makes a driver per session on one model
  for (int32_t t : tokens)
    if (t < 0 || static_cast<size_t>(t) >= n_vocab_)
      throw Error("language model: logits restricted to token " + std::to_string(t) +
                  ", outside the vocabulary of " + std::to_string(n_vocab_));
  std::unique_ptr<RestrictedHead> head;
  if (!tokens.empty() && head_on_cpu_) {
    const model::GgufFile file(path_);
    if (RestrictedHead::can_compute(file))
      head = std::make_unique<RestrictedHead>(file, tokens, n_embd_, static_cast<int>(n_vocab_),
                                              repack_weights_);
  }
  logit_rows_.clear();  // rows of the previous setting
  logit_tokens_ = tokens;
  restricted_head_ = std::move(head);
}

PrefillResult LlamaLanguageModel::append(const std::vector<Segment>& segments, LogitRows rows) {
  // Text is tokenized per segment, as StreamVLN tokenizes around its image placeholders.
  std::vector<std::vector<int32_t>> tokenized(segments.size());
  std::vector<Piece> pieces;
  for (size_t s = 0; s < segments.size(); ++s) {
    const Segment& segment = segments[s];
    Piece piece;
    if (!segment.is_text()) {
      if (segment.embeddings.size() % static_cast<size_t>(n_embd_) != 0)
        throw Error("language model: an embedding segment holds " +
                    std::to_string(segment.embeddings.size()) + " floats, not a multiple of " +
                    std::to_string(n_embd_) + " (the LLM's embedding_length)");
      if (segment.tap && tap_layers_.empty())
        throw Error("language model: a segment asks for a tap but no tap layer was configured");
      piece.embeddings = segment.embeddings.data();
      piece.count = static_cast<int>(segment.embeddings.size() / n_embd_);
      piece.tap = segment.tap;
    } else {
      tokenized[s] = segment.tokens.empty() ? tokenize(segment.text) : segment.tokens;
      piece.tokens = tokenized[s].data();
      piece.count = static_cast<int>(tokenized[s].size());
    }
    if (piece.count > 0) pieces.push_back(piece);
  }
  // All or nothing: a failed append leaves the cache as it was.
  const int start_position = position();
  try {
    return append_pieces(pieces, rows);
  } catch (...) {
    if (position() != start_position) truncate(start_position);
    throw;
  }
}

PrefillResult LlamaLanguageModel::append_pieces(const std::vector<Piece>& pieces, LogitRows rows) {
  const auto start = Clock::now();
  tap_.ms = 0;
  PrefillResult result;
  result.tapped.resize(tap_layers_.size());
  int total = 0;
  for (const auto& piece : pieces) total += piece.count;
  require_room(total);  // before any decode: nothing to roll back
  if (rows.count < 1 || rows.skip_last < 0 || rows.count + rows.skip_last > total)
    throw Error("language model: logits for " + std::to_string(rows.count) + " rows ending " +
                std::to_string(rows.skip_last) + " before the end of a " + std::to_string(total) +
                "-position append");
  const int first_logit = total - rows.skip_last - rows.count;
  const int end_logit = total - rows.skip_last;
  logit_rows_.clear();
  int done = 0;
  for (const auto& piece : pieces) {
    for (int r = 0; r < piece.count; r += n_batch_) {
      const int n = std::min(piece.count - r, n_batch_);
      std::vector<int> tap_rows;
      if (piece.tap)
        for (int i = 0; i < n; ++i) tap_rows.push_back(i);
      decode_chunk(piece.tokens ? piece.tokens + r : nullptr,
                   piece.embeddings ? piece.embeddings + static_cast<size_t>(r) * n_embd_ : nullptr,
                   n, first_logit - done, end_logit - done, tap_rows, &result);
      done += n;
    }
  }
  result.ms = ms_since(start);
  result.tap_ms = tap_.ms;
  return result;
}

PrefillResult LlamaLanguageModel::append_tokens(const std::vector<int32_t>& tokens) {
  return append({Segment::from_tokens(tokens)}, LogitRows{});
}

const float* LlamaLanguageModel::logit_row(int index) const {
  if (index < 0 || index >= logit_row_count())
    throw Error("language model: logit row " + std::to_string(index) + " of " +
                std::to_string(logit_row_count()) + " kept");
  return logit_rows_.data() + static_cast<size_t>(index) * n_vocab_;
}

std::vector<float> LlamaLanguageModel::logits() const {
  if (logit_rows_.empty()) throw Error("language model: no logits: append something first");
  return std::vector<float>(logit_rows_.end() - static_cast<std::ptrdiff_t>(n_vocab_),
                            logit_rows_.end());
}

int32_t LlamaLanguageModel::greedy_token() const {
  if (logit_rows_.empty()) throw Error("language model: no logits: append something first");
  const float* row = logit_rows_.data() + logit_rows_.size() - n_vocab_;
  return static_cast<int32_t>(std::max_element(row, row + n_vocab_) - row);
}

Generation LlamaLanguageModel::generate(int max_tokens, const std::vector<int32_t>& stop_tokens) {
  const auto start = Clock::now();
  Generation generation;
  for (int i = 0; i < max_tokens; ++i) {
    const int32_t token = greedy_token();
    generation.tokens.push_back(token);
    bool stop = false;
    for (int32_t s : stop_tokens) stop = stop || token == s;
    // A stop token is left for the caller to append with whatever follows it.
    if (stop) break;
    PrefillResult ignored;
    logit_rows_.clear();
    decode_chunk(&token, nullptr, 1, 0, 1, {}, &ignored);
    ++generation.decode_steps;
  }
  generation.text = detokenize(generation.tokens);
  generation.decode_ms = ms_since(start);
  return generation;
}

}  // namespace

}  // namespace edgevln::llm

namespace edgevln {

std::unique_ptr<LanguageModel> LanguageModel::load(const std::string& path, const Options& options,
                                                   const RuntimeOptions& runtime) {
  return std::make_unique<llm::LlamaLanguageModel>(path, options, runtime);
}

}  // namespace edgevln
