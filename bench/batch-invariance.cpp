// Are the LLM's logits the same whatever the batches the sequence enters in? The driver's step-0
// prompt (system, task, the first frame of FRAMES_DIR encoded by VISION, the turn end) followed
// by a teacher-forced answer (the assistant header, ACTIONS actions, <|im_end|>) is appended in
// several splits, and the logits of the answer's positions are compared with those of the fast
// strategy's split (answer tokens in one batch after the prompt). The splits differ only in how
// many rows each llama_decode holds: the same tokens and embedding rows at the same positions.
// Usage: bench-batch-invariance LLM VISION FRAMES_DIR [ACTIONS] [exact] [no-repack]
// (`exact`: F32 KV cache without flash attention; `no-repack`: RuntimeOptions::repack_weights
// off). Prints, per split, the largest logit difference (absolute, and relative to the largest
// logit), how many rows change their top-1 token or their top-2 order, and how many constrained
// action choices (the driver's decisions, AnswerDecoder) change; then the smallest decision
// margin, for scale.
#include <edgevln/edgevln.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "driver/answer-decoder.h"
#include "driver/streamvln-prompt.h"
#include "eval/frame-directory.h"

namespace {

using Rows = std::vector<std::vector<float>>;  // the answer positions' logits, oldest first

Rows kept_rows(const edgevln::LanguageModel& llm) {
  Rows rows;
  for (int r = 0; r < llm.logit_row_count(); ++r)
    rows.emplace_back(llm.logit_row(r), llm.logit_row(r) + llm.vocab_size());
  return rows;
}

std::pair<int, int> top_two(const std::vector<float>& row) {
  int first = 0, second = -1;
  for (int i = 1; i < static_cast<int>(row.size()); ++i) {
    if (row[i] > row[first]) {
      second = first;
      first = i;
    } else if (second < 0 || row[i] > row[second]) {
      second = i;
    }
  }
  return {first, second};
}

// The decoder's choice for each answer row (the token after it is forced when the grammar
// leaves no choice) and that choice's margin (+inf for a forced one).
struct Decisions {
  std::vector<int32_t> choice;
  std::vector<float> margin;
};

Decisions decide(const edgevln::LanguageModel& llm, int actions, const std::vector<int32_t>& answer,
                 const Rows& rows) {
  edgevln::driver::AnswerDecoder decoder(llm, true, actions, actions);
  decoder.begin();
  decoder.accept(answer[0]);  // predicted by the prompt's last row, not compared
  Decisions d;
  for (size_t k = 0; k + 1 < answer.size(); ++k) {
    float margin = std::numeric_limits<float>::infinity();
    d.choice.push_back(decoder.select(rows[k].data(), &margin));
    d.margin.push_back(margin);
    decoder.accept(answer[k + 1]);
  }
  return d;
}

struct Split {
  const char* name;
  std::function<Rows()> run;
};

}  // namespace

int main(int argc, char** argv) {
  if (argc < 4) {
    std::fprintf(stderr,
                 "usage: %s LLM.gguf VISION.gguf FRAMES_DIR [ACTIONS] [exact] [no-repack]\n",
                 argv[0]);
    return 2;
  }
  try {
    int actions = 4;
    edgevln::LanguageModel::Options llm_options;
    edgevln::RuntimeOptions runtime;
    for (int i = 4; i < argc; ++i) {
      const std::string arg = argv[i];
      if (arg == "exact")
        llm_options.exact_attention = true;
      else if (arg == "no-repack")
        runtime.repack_weights = false;
      else if (std::atoi(arg.c_str()) > 0)
        actions = std::atoi(arg.c_str());
      else
        throw edgevln::Error("unknown argument '" + arg + "' (expected ACTIONS, exact, no-repack)");
    }
    const edgevln::eval::FrameDirectory frames(argv[3]);
    auto vision = edgevln::VisionEncoder::load(argv[2], runtime);
    auto llm = edgevln::LanguageModel::load(argv[1], llm_options, runtime);
    const auto frame = vision->encode(frames.load(0).rgb);
    const auto prompt = edgevln::driver::first_turn(frames.instruction(), {}, frame, false);

    // The answer: header, actions cycling forward, forward, left, right, then <|im_end|>.
    const edgevln::driver::AnswerDecoder decoder(*llm, true, actions, actions);
    std::vector<edgevln::Action> chunk;
    const edgevln::Action cycle[] = {edgevln::Action::Forward, edgevln::Action::Forward,
                                     edgevln::Action::TurnLeft, edgevln::Action::TurnRight};
    for (int a = 0; a < actions; ++a) chunk.push_back(cycle[a % 4]);
    std::vector<int32_t> answer = decoder.header();
    const auto chunk_ids = decoder.chunk_tokens(chunk);
    answer.insert(answer.end(), chunk_ids.begin(), chunk_ids.end());
    answer.push_back(decoder.end_token());
    const int k = static_cast<int>(answer.size());

    auto& model = *llm;
    auto batched = [&](std::vector<edgevln::Segment> segments) {
      model.truncate(0);
      segments.push_back(edgevln::Segment::from_tokens(answer));
      model.append(segments, edgevln::LogitRows{k, 0});
      return kept_rows(model);
    };
    auto prompt_then = [&](const std::vector<size_t>& answer_batches) {
      model.truncate(0);
      model.append(prompt);
      Rows rows;
      size_t start = 0;
      for (size_t n : answer_batches) {
        std::vector<int32_t> part(answer.begin() + static_cast<std::ptrdiff_t>(start),
                                  answer.begin() + static_cast<std::ptrdiff_t>(start + n));
        model.append({edgevln::Segment::from_tokens(part)},
                     edgevln::LogitRows{static_cast<int>(n), 0});
        const Rows more = kept_rows(model);
        rows.insert(rows.end(), more.begin(), more.end());
        start += n;
      }
      return rows;
    };
    const std::vector<Split> splits = {
        {"answer in one batch (fast)", [&] { return batched(prompt); }},
        {"the same again", [&] { return batched(prompt); }},
        {"answer token by token (faithful)",
         [&] { return prompt_then(std::vector<size_t>(static_cast<size_t>(k), 1)); }},
        {"answer in two batches",
         [&] {
           return prompt_then({static_cast<size_t>(k / 2), static_cast<size_t>(k - k / 2)});
         }},
        {"turn end and answer in one batch",
         [&] {
           auto segments = prompt;
           const auto end = model.tokenize(segments.back().text);
           segments.back() = edgevln::Segment::from_tokens(end);
           segments.back().tokens.insert(segments.back().tokens.end(), answer.begin(),
                                         answer.end());
           model.truncate(0);
           model.append(segments, edgevln::LogitRows{k, 0});
           return kept_rows(model);
         }},
        {"first text split in two batches",
         [&] {
           auto segments = prompt;
           const auto text = model.tokenize(segments.front().text);
           const auto half = text.begin() + static_cast<std::ptrdiff_t>(text.size() / 2);
           segments.front() = edgevln::Segment::from_tokens({text.begin(), half});
           segments.insert(segments.begin() + 1, edgevln::Segment::from_tokens({half, text.end()}));
           return batched(segments);
         }},
    };

    int positions = 0;
    for (const auto& s : prompt)
      positions += s.is_text() ? static_cast<int>(model.tokenize(s.text).size())
                               : static_cast<int>(s.embeddings.size()) / model.embedding_dim();
    std::printf("%s, %d prompt positions + %d answer tokens compared, %s, %s\n", argv[1], positions,
                k,
                llm_options.exact_attention ? "exact attention (F32 KV, no flash attention)"
                                            : "default attention",
                runtime.repack_weights ? "repacked weights" : "no repack");
    const Rows reference = splits[0].run();
    const Decisions ref_decisions = decide(model, actions, answer, reference);
    float scale = 0;
    for (const auto& row : reference)
      for (float v : row) scale = std::max(scale, std::fabs(v));
    float min_margin = std::numeric_limits<float>::infinity();
    for (float m : ref_decisions.margin) min_margin = std::min(min_margin, m);
    std::printf("largest |logit| %.3f; smallest decision margin %.4g over %d decisions\n", scale,
                min_margin, actions);
    std::printf("%-34s %10s %10s %7s %7s %9s %10s\n", "split vs answer in one batch", "max |d|",
                "max rel", "top-1", "top-2", "decisions", "min margin");
    for (size_t s = 1; s < splits.size(); ++s) {
      const Rows rows = splits[s].run();
      const Decisions decisions = decide(model, actions, answer, rows);
      float max_abs = 0;
      int top1 = 0, top2 = 0, changed = 0;
      float margin = std::numeric_limits<float>::infinity();
      for (size_t r = 0; r < rows.size(); ++r) {
        for (size_t v = 0; v < rows[r].size(); ++v)
          max_abs = std::max(max_abs, std::fabs(rows[r][v] - reference[r][v]));
        const auto a = top_two(reference[r]), b = top_two(rows[r]);
        top1 += a.first != b.first;
        top2 += a != b;
      }
      for (size_t r = 0; r < decisions.choice.size(); ++r) {
        changed += decisions.choice[r] != ref_decisions.choice[r];
        margin = std::min(margin, decisions.margin[r]);
      }
      std::printf("%-34s %10.3g %10.3g %3d/%-3d %3d/%-3d %4d/%-4d %10.4g\n", splits[s].name,
                  max_abs, max_abs / scale, top1, k, top2, k, changed, actions, margin);
    }
    return 0;
  } catch (const edgevln::Error& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
}
