#include "cli/turn-runner.h"

#include <cstdio>

#include <nlohmann/json.hpp>

#include "common/atomic-file.h"
#include "common/npy.h"

#include "driver/action-parser.h"
#include "driver/answer-decoder.h"
#include "driver/streamvln-prompt.h"

namespace edgevln::cli {

TurnReport run_first_turn(LanguageModel& llm, VisionEncoder& vision, const std::string& instruction,
                          const std::vector<Image>& memory, const Image& current, bool tap,
                          int max_tokens) {
  TurnReport report;
  std::vector<std::vector<float>> memory_blocks;
  VisionTiming timing;
  for (const auto& image : memory) {
    memory_blocks.push_back(vision.encode(image, &timing));
    report.vision_ms += timing.preprocess_ms + timing.compute_ms;
  }
  auto current_block = vision.encode(current, &timing);
  report.vision_ms += timing.preprocess_ms + timing.compute_ms;

  llm.truncate(0);
  report.prompt = driver::first_turn(instruction, memory_blocks, std::move(current_block), tap);
  const auto prefill = llm.append(report.prompt);
  report.first_logits = llm.logits();
  const driver::AnswerDecoder unconstrained(llm, false, 1, 1);
  const auto generation = llm.generate(max_tokens, unconstrained.stop_tokens());
  report.text = generation.text;
  report.actions = driver::parse_actions(generation.text);
  report.prompt_tokens = prefill.tokens;
  report.prefill_ms = prefill.ms;
  report.decode_ms = generation.decode_ms;
  report.decode_steps = generation.decode_steps;
  if (!prefill.tapped.empty()) report.tapped = prefill.tapped.front();
  report.tapped_rows = prefill.tapped_rows;
  return report;
}

void print_turn(const TurnReport& report) {
  std::printf("generated: %s\nactions:", report.text.c_str());
  for (Action a : report.actions) std::printf(" %s", action_name(a));
  std::printf("\nprompt tokens %d, decode steps %d, tapped rows %d\n", report.prompt_tokens,
              report.decode_steps, report.tapped_rows);
  std::printf("timings: vision %.1f ms, prefill %.1f ms, decode %.1f ms\n", report.vision_ms,
              report.prefill_ms, report.decode_ms);
}

void dump_turn(const TurnReport& report, const LanguageModel& llm, const std::string& dir) {
  make_directories(dir);
  nlohmann::json segments = nlohmann::json::array();
  std::vector<float> rows;
  const size_t dim = static_cast<size_t>(llm.embedding_dim());
  for (const auto& segment : report.prompt) {
    if (segment.is_text()) {
      segments.push_back({{"tokens", llm.tokenize(segment.text)}});
    } else {
      const size_t first = rows.size() / dim;
      rows.insert(rows.end(), segment.embeddings.begin(), segment.embeddings.end());
      segments.push_back({{"rows", {first, rows.size() / dim}}, {"tap", segment.tap}});
    }
  }
  write_file_atomic(dir + "/prompt.json", nlohmann::json({{"segments", segments}}).dump(1));
  save_npy(dir + "/embeddings.npy", rows, {rows.size() / dim, dim});
  save_npy(dir + "/logits.npy", report.first_logits, {report.first_logits.size()});
  save_npy(dir + "/tap.npy", report.tapped, {static_cast<size_t>(report.tapped_rows), dim});
  write_file_atomic(dir + "/generated.json", nlohmann::json({{"text", report.text}}).dump());
}

}  // namespace edgevln::cli
