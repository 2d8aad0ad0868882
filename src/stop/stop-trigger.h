// The causal trigger with hysteresis that turns ranks into a STOP: it tracks the running
// maximum m_t of the rank and fires once m_t > threshold and r_t <= m_t - margin, after at
// least min_steps decisions, so it answers a peak that has turned over, not every local one.
#pragma once

#include <edgevln/edgevln.h>

namespace edgevln::stop {

class TriggerState {
 public:
  explicit TriggerState(const StopTrigger& trigger) : trigger_(trigger) {}
  // One decision's rank; true when the trigger fires at it.
  bool update(float rank);

 private:
  StopTrigger trigger_;
  float maximum_ = -1.0f;
  int decisions_ = 0;
};

}  // namespace edgevln::stop
