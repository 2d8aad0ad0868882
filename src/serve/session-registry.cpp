#include "serve/session-registry.h"

#include <algorithm>
#include <cstdio>

#include "serve/http-error.h"

namespace edgevln::serve {

SessionRegistry::SessionRegistry(size_t max_sessions, std::chrono::milliseconds idle_timeout,
                                 std::function<void(size_t)> on_expired)
    : max_sessions_(max_sessions),
      idle_timeout_(idle_timeout),
      on_expired_(std::move(on_expired)),
      random_(std::random_device{}()) {
  if (max_sessions_ < 1) throw Error("serve: --max-sessions must be >= 1");
  if (idle_timeout_.count() < 1) throw Error("serve: --session-timeout must be > 0");
  reaper_ = std::thread([this] { reap(); });
}

SessionRegistry::~SessionRegistry() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
  }
  wake_.notify_all();
  reaper_.join();
}

void SessionRegistry::reap() {
  // Wakes often enough that a session closes at most a quarter timeout (or a second) late.
  const auto period = std::min<std::chrono::milliseconds>(
      idle_timeout_ / 4 + std::chrono::milliseconds(1), std::chrono::seconds(1));
  std::unique_lock<std::mutex> lock(mutex_);
  while (!wake_.wait_for(lock, period, [this] { return stopping_; })) {
    lock.unlock();
    expire_idle();
    lock.lock();
  }
}

void SessionRegistry::add(const std::shared_ptr<Session>& session, const std::string& id) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (sessions_.size() >= max_sessions_)
    throw HttpError(429, "too_many_sessions",
                    "all " + std::to_string(max_sessions_) +
                        " sessions (--max-sessions) are open: delete one or wait for an idle one "
                        "to time out");
  std::string key = id;
  if (key.empty()) {
    do {
      char buffer[17];
      std::snprintf(buffer, sizeof(buffer), "%016llx", static_cast<unsigned long long>(random_()));
      key = buffer;
    } while (sessions_.count(key));
  } else if (sessions_.count(key)) {
    throw HttpError(409, "conflict", "session '" + key + "' exists already");
  }
  session->id = key;
  session->last_used = std::chrono::steady_clock::now();
  sessions_[key] = session;
}

std::shared_ptr<Session> SessionRegistry::find(const std::string& id) {
  std::lock_guard<std::mutex> lock(mutex_);
  const auto it = sessions_.find(id);
  if (it == sessions_.end()) return nullptr;
  it->second->last_used = std::chrono::steady_clock::now();
  return it->second;
}

void SessionRegistry::touch(Session& session) {
  std::lock_guard<std::mutex> lock(mutex_);
  session.last_used = std::chrono::steady_clock::now();
}

bool SessionRegistry::remove(const std::string& id) {
  std::shared_ptr<Session> closing;  // released outside the lock
  std::lock_guard<std::mutex> lock(mutex_);
  const auto it = sessions_.find(id);
  if (it == sessions_.end()) return false;
  closing = std::move(it->second);
  sessions_.erase(it);
  return true;
}

size_t SessionRegistry::expire_idle() {
  std::vector<std::shared_ptr<Session>> closing;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto now = std::chrono::steady_clock::now();
    for (auto it = sessions_.begin(); it != sessions_.end();) {
      if (now - it->second->last_used > idle_timeout_) {
        closing.push_back(std::move(it->second));
        it = sessions_.erase(it);
      } else {
        ++it;
      }
    }
  }
  if (!closing.empty() && on_expired_) on_expired_(closing.size());
  return closing.size();
}

size_t SessionRegistry::size() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return sessions_.size();
}

size_t SessionRegistry::parked_context_bytes() const {
  std::lock_guard<std::mutex> lock(mutex_);
  size_t bytes = 0;
  for (const auto& entry : sessions_) bytes += entry.second->parked_bytes.load();
  return bytes;
}

}  // namespace edgevln::serve
