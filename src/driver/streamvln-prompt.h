// StreamVLN's turn protocol (its streamvln/streamvln_eval.py; docs/driver.md): the exact texts
// of a window's first turn and of the turns appended after it, as prompt segments with the
// image blocks in place.
#pragma once

#include <edgevln/edgevln.h>

#include <string>
#include <vector>

namespace edgevln::driver {

// The phrases StreamVLN's evaluation picks from before the current image.
const std::vector<std::string>& streamvln_image_phrases();

// The text a window's first turn opens with: up to the memory block (with memory), or up to
// the image phrase, which the same text segment goes on with (without).
std::string window_opening_text(const std::string& instruction, bool with_memory);

// A window's first turn up to its memory block, that block included (absent when pruning left
// no row): what the turn shares with every frame that may become current.
std::vector<Segment> window_memory_prefix(const std::string& instruction,
                                          const std::vector<std::vector<float>>& memory_blocks);

// First turn of a window: system prompt, task with the instruction, the memory sentence with
// the memory blocks when `with_memory` (StreamVLN: every window but the one at step 0), the
// current frame, then the empty assistant turn.
std::vector<Segment> window_first_turn(const std::string& instruction, bool with_memory,
                                       const std::vector<std::vector<float>>& memory_blocks,
                                       std::vector<float> current_frame, bool tap_current,
                                       const std::string& image_phrase = "you can see ");

// The same, with the memory sentence exactly when there are memory frames.
std::vector<Segment> first_turn(const std::string& instruction,
                                const std::vector<std::vector<float>>& memory_frames,
                                std::vector<float> current_frame, bool tap_current,
                                const std::string& image_phrase = "you can see ");

// A later turn of the same window, appended right after the previous generation's
// <|im_end|> (which the caller appends first when the generator left it out of the cache).
std::vector<Segment> later_turn(std::vector<float> current_frame, bool tap_current,
                                const std::string& image_phrase = "you can see ");

}  // namespace edgevln::driver
