#include "stop/stop-trigger.h"

#include <algorithm>

namespace edgevln::stop {

bool TriggerState::update(float rank) {
  ++decisions_;
  maximum_ = std::max(maximum_, rank);
  return decisions_ >= trigger_.min_steps && maximum_ > trigger_.threshold &&
         rank <= maximum_ - trigger_.margin;
}

}  // namespace edgevln::stop
