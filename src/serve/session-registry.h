// The open sessions: ids, the limit on how many, and closing the idle ones.
#pragma once

#include <chrono>
#include <condition_variable>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <random>
#include <string>
#include <thread>

#include "serve/shared-backbone.h"

namespace edgevln::serve {

class SessionRegistry {
 public:
  // `on_expired` is called (outside the registry's lock) with how many idle sessions closed.
  SessionRegistry(size_t max_sessions, std::chrono::milliseconds idle_timeout,
                  std::function<void(size_t)> on_expired);
  ~SessionRegistry();  // stops the reaper

  // Adds `session` under a fresh random id, or under `id` when given (replacing no one);
  // HttpError 429 when max_sessions are open, 409 when `id` is taken.
  void add(const std::shared_ptr<Session>& session, const std::string& id = "");
  // The session, its idle clock restarted; null when there is none.
  std::shared_ptr<Session> find(const std::string& id);
  // Restarts the idle clock (after a long step, so it is not counted as idle time).
  void touch(Session& session);
  bool remove(const std::string& id);
  // Closes sessions idle longer than the timeout; returns how many.
  size_t expire_idle();

  size_t size() const;
  size_t parked_context_bytes() const;
  size_t max_sessions() const { return max_sessions_; }

 private:
  void reap();

  const size_t max_sessions_;
  const std::chrono::milliseconds idle_timeout_;
  std::function<void(size_t)> on_expired_;
  mutable std::mutex mutex_;
  std::map<std::string, std::shared_ptr<Session>> sessions_;
  std::mt19937_64 random_;
  std::condition_variable wake_;
  bool stopping_ = false;
  std::thread reaper_;
};

}  // namespace edgevln::serve
