// One thread that runs the pipelined driver's jobs in order while the robot executes its chunk.
//
// The models are not thread-safe, so the driver and the worker take turns: pause() returns once
// no job runs (the one running is finished, not interrupted) and holds later jobs back until
// resume(). Jobs still queued at pause() stay queued; a job checks for itself whether it is
// still wanted when it starts, and a long one asks pause_requested() as it goes and returns
// early, so that a pause waits little.
#pragma once

#include <atomic>
#include <condition_variable>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>

namespace edgevln::driver {

class BackgroundWorker {
 public:
  BackgroundWorker();
  ~BackgroundWorker();  // asks the running job to stop and waits for it; drops the queued ones
  BackgroundWorker(const BackgroundWorker&) = delete;
  BackgroundWorker& operator=(const BackgroundWorker&) = delete;

  void post(std::function<void()> job);
  // Milliseconds spent waiting for the running job. Pauses nest: each needs its resume().
  double pause();
  void resume();
  // Returns once no job runs and none is queued (or a pause holds the queued ones back).
  void wait_until_idle();
  // Whether a pause is waiting or in force: a running job's cue to stop at its next piece.
  bool pause_requested() const { return pauses_ > 0; }
  void drop_queued();
  // Milliseconds the jobs that ended since the last call ran for.
  double take_busy_ms();

 private:
  void run();

  std::mutex mutex_;
  std::condition_variable changed_;
  std::deque<std::function<void()>> jobs_;
  std::atomic<int> pauses_{0};  // changed under mutex_; read by a running job
  bool running_ = false;
  bool stopping_ = false;
  double busy_ms_ = 0;
  std::thread thread_;  // last: started once the state above exists
};

}  // namespace edgevln::driver
