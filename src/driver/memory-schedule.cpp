#include "driver/memory-schedule.h"

#include <algorithm>

namespace edgevln::driver {

std::vector<int> memory_steps(int window_start_step, int memory_frames) {
  std::vector<int> steps;
  if (window_start_step <= 0 || memory_frames <= 0) return steps;
  const int stride = std::max(1, window_start_step / memory_frames);
  for (int t = 0; t < window_start_step && static_cast<int>(steps.size()) < memory_frames;
       t += stride)
    steps.push_back(t);
  return steps;
}

bool may_become_memory(int frame_step, int now, const WindowSchedule& schedule) {
  const long long m_frames = schedule.memory_frames, f = frame_step;
  if (m_frames <= 0) return false;
  if (f == 0) return true;
  const long long earliest = std::max<long long>(now, f + 1);
  if (schedule.longest_chunk <= 0) return earliest < (f + 1) * m_frames;
  const long long w = std::max(1, schedule.window_steps);
  // Window starts lie in [w*k, w*k + longest_chunk - 1]; s only grows with k, and s > f
  // cannot divide f.
  for (long long k = std::max(1LL, earliest / w); (w * k) / m_frames <= f; ++k) {
    for (long long t0 = std::max(w * k, earliest); t0 < w * k + schedule.longest_chunk; ++t0) {
      const long long s = std::max(1LL, t0 / m_frames);
      if (f % s == 0 && f / s < m_frames) return true;
    }
  }
  return false;
}

}  // namespace edgevln::driver
