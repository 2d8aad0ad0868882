#include "driver/background-worker.h"

#include "common/elapsed.h"

namespace edgevln::driver {

BackgroundWorker::BackgroundWorker() : thread_([this] { run(); }) {}

BackgroundWorker::~BackgroundWorker() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
    ++pauses_;  // a running job that asks pause_requested() stops early
    jobs_.clear();
  }
  changed_.notify_all();
  thread_.join();
}

void BackgroundWorker::post(std::function<void()> job) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    jobs_.push_back(std::move(job));
  }
  changed_.notify_all();
}

double BackgroundWorker::pause() {
  const auto start = Clock::now();
  std::unique_lock<std::mutex> lock(mutex_);
  ++pauses_;
  changed_.notify_all();  // a wait_until_idle() need not wait for the queued jobs any more
  changed_.wait(lock, [this] { return !running_; });
  return ms_since(start);
}

void BackgroundWorker::resume() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (pauses_ > 0) --pauses_;
  }
  changed_.notify_all();
}

void BackgroundWorker::wait_until_idle() {
  std::unique_lock<std::mutex> lock(mutex_);
  changed_.wait(lock, [this] { return !running_ && (jobs_.empty() || pauses_ > 0); });
}

void BackgroundWorker::drop_queued() {
  std::lock_guard<std::mutex> lock(mutex_);
  jobs_.clear();
}

double BackgroundWorker::take_busy_ms() {
  std::lock_guard<std::mutex> lock(mutex_);
  const double ms = busy_ms_;
  busy_ms_ = 0;
  return ms;
}

void BackgroundWorker::run() {
  std::unique_lock<std::mutex> lock(mutex_);
  while (true) {
    changed_.wait(lock, [this] { return stopping_ || (pauses_ == 0 && !jobs_.empty()); });
    if (stopping_) return;
    auto job = std::move(jobs_.front());
    jobs_.pop_front();
    running_ = true;
    lock.unlock();
    const auto start = Clock::now();
    job();  // jobs catch their own errors: the driver reports them at its next call
    const double ms = ms_since(start);
    lock.lock();
    running_ = false;
    busy_ms_ += ms;
    changed_.notify_all();
  }
}

}  // namespace edgevln::driver
