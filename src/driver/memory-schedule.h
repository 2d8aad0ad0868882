// Which earlier frames a window re-injects (StreamVLN's slice(0, t0, t0 // 8); docs/driver.md),
// and how long a frame can still be one.
#pragma once

#include <vector>

namespace edgevln::driver {

// Steps 0, s, 2s, ... < t0 with s = t0 / memory_frames (StreamVLN's slice(0, t0, t0 // 8)),
// at most memory_frames of them. With t0 < memory_frames (possible only when windows drift)
// s is 1.
std::vector<int> memory_steps(int window_start_step, int memory_frames);

struct WindowSchedule {
  int window_steps = 32;
  int memory_frames = 8;
  // The longest chunk the decoder can return, 0 when unbounded. A window opens at the first
  // call at or after a multiple of window_steps, so at most longest_chunk - 1 steps late.
  int longest_chunk = 0;
};

// Whether the frame of `frame_step` is a memory frame of some window that starts at a step
// >= max(now, frame_step + 1). Exact when the chunk length is bounded; otherwise it only uses
// that s = t0 / M must divide the frame step (so t0 < (frame_step + 1) * M).
bool may_become_memory(int frame_step, int now, const WindowSchedule& schedule);

}  // namespace edgevln::driver
