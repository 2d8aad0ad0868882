#include "driver/streamvln-prompt.h"

namespace edgevln::driver {

namespace {
const char* const kSystem = "<|im_start|>system\nYou are a helpful assistant.<|im_end|>\n";
const char* const kTaskBefore =
    "<|im_start|>user\nYou are an autonomous navigation assistant. Your task is to ";
const char* const kTaskAfter =
    " Devise an action sequence to follow the instruction using the four actions: TURN LEFT (←) "
    "or TURN RIGHT (→) by 15 degrees, MOVE FORWARD (↑) by 25 centimeters, or STOP.";
const char* const kMemory = " These are your historical observations ";
const char* const kTurnEnd = ".<|im_end|>\n<|im_start|>assistant\n<|im_end|>\n";
// StreamVLN's evaluation concatenates the generated ids (ending in <|im_end|>) with the next
// user turn directly: no newline between them, unlike its training data.
const char* const kLaterUser = "<|im_start|>user\n";
}  // namespace

const std::vector<std::string>& streamvln_image_phrases() {
  static const std::vector<std::string> phrases = {
      "you can see ",        "in front of you is ", "there is ",        "you can spot ",
      "you are toward the ", "ahead of you is ",    "in your sight is "};
  return phrases;
}

std::string window_opening_text(const std::string& instruction, bool with_memory) {
  return std::string(kSystem) + kTaskBefore + instruction + kTaskAfter +
         (with_memory ? kMemory : "");
}

std::vector<Segment> window_memory_prefix(const std::string& instruction,
                                          const std::vector<std::vector<float>>& memory_blocks) {
  std::vector<Segment> segments = {Segment::from_text(window_opening_text(instruction, true))};
  std::vector<float> memory;
  for (const auto& block : memory_blocks) memory.insert(memory.end(), block.begin(), block.end());
  if (!memory.empty()) segments.push_back(Segment::from_embeddings(std::move(memory)));
  return segments;
}

std::vector<Segment> window_first_turn(const std::string& instruction, bool with_memory,
                                       const std::vector<std::vector<float>>& memory_blocks,
                                       std::vector<float> current_frame, bool tap_current,
                                       const std::string& image_phrase) {
  std::vector<Segment> segments;
  std::string text = window_opening_text(instruction, false);
  if (with_memory) {
    segments = window_memory_prefix(instruction, memory_blocks);
    text = ".";
  }
  segments.push_back(Segment::from_text(text + " " + image_phrase));
  segments.push_back(Segment::from_embeddings(std::move(current_frame), tap_current));
  segments.push_back(Segment::from_text(kTurnEnd));
  return segments;
}

std::vector<Segment> first_turn(const std::string& instruction,
                                const std::vector<std::vector<float>>& memory_frames,
                                std::vector<float> current_frame, bool tap_current,
                                const std::string& image_phrase) {
  return window_first_turn(instruction, !memory_frames.empty(), memory_frames,
                           std::move(current_frame), tap_current, image_phrase);
}

std::vector<Segment> later_turn(std::vector<float> current_frame, bool tap_current,
                                const std::string& image_phrase) {
  std::vector<Segment> segments;
  segments.push_back(Segment::from_text(std::string(kLaterUser) + image_phrase));
  segments.push_back(Segment::from_embeddings(std::move(current_frame), tap_current));
  segments.push_back(Segment::from_text(kTurnEnd));
  return segments;
}

}  // namespace edgevln::driver
