#include "driver/frame-cache.h"

namespace edgevln::driver {

void FrameCache::put(int step, CachedFrame frame) {
  frames_[step] = std::move(frame);
}

CachedFrame* FrameCache::find(int step) {
  auto it = frames_.find(step);
  return it == frames_.end() ? nullptr : &it->second;
}

void FrameCache::evict(int now, const WindowSchedule& schedule) {
  for (auto it = frames_.begin(); it != frames_.end();)
    it = may_become_memory(it->first, now, schedule) ? std::next(it) : frames_.erase(it);
}

DriverMemory FrameCache::memory() const {
  DriverMemory m;
  for (const auto& [step, frame] : frames_) {
    m.cached_image_bytes += frame.image.rgb.size();
    m.cached_embedding_bytes += frame.embedding.size() * sizeof(float);
    ++m.frames;
  }
  return m;
}

}  // namespace edgevln::driver
