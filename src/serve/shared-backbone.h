// One vision encoder and one LLM shared by every session of the server.
//
// The LLM has a single KV cache, so sessions take turns: a Lease gives one session exclusive
// use of both models, and when the lease passes to a different session the cache's contents
// are parked in the session that had it (LanguageModel::save_context) and the new session's
// own contents are put back (restore_context). Each driver therefore finds the cache exactly
// as it left it, and its actions do not depend on how requests of other sessions interleave
// (docs/serving.md, "One backbone, many sessions"). A pipelined driver's background work runs
// only while its session holds the cache: it is paused before the cache passes on.
#pragma once

#include <edgevln/edgevln.h>

#include <atomic>
#include <chrono>
#include <memory>
#include <mutex>
#include <string>

namespace edgevln::serve {

// One episode: its driver and, while another session owns the LLM, its parked cache.
struct Session {
  std::string id;
  std::string instruction;
  std::unique_ptr<Driver> driver;
  std::vector<uint8_t> parked_context;  // guarded by the lease
  std::atomic<size_t> parked_bytes{0};  // its size, readable without the lease
  bool stopped = false;                 // /eval_vln: a STOP was returned; later requests get [0]
  std::chrono::steady_clock::time_point last_used;
};

class SharedBackbone {
 public:
  SharedBackbone(VisionEncoder& vision, LanguageModel& llm, const DriverOptions& options,
                 const StopHead* stop_head = nullptr);

  // Exclusive use of the models, with the LLM's cache holding `session`'s context.
  class Lease {
   public:
    Session& session() { return *session_; }

   private:
    friend class SharedBackbone;
    Lease(std::unique_lock<std::timed_mutex> lock, std::shared_ptr<Session> session)
        : lock_(std::move(lock)), session_(std::move(session)) {}
    std::unique_lock<std::timed_mutex> lock_;
    std::shared_ptr<Session> session_;
  };

  // Waits up to `wait` for the models (HttpError 503 "busy" after that).
  Lease acquire(const std::shared_ptr<Session>& session, std::chrono::milliseconds wait);
  // A driver for a new session, its instruction set.
  std::unique_ptr<Driver> create_driver(const std::string& instruction,
                                        std::chrono::milliseconds wait);
  uint64_t context_switches() const { return switches_.load(); }

 private:
  std::unique_lock<std::timed_mutex> lock(std::chrono::milliseconds wait);

  VisionEncoder& vision_;
  LanguageModel& llm_;
  DriverOptions options_;
  const StopHead* stop_head_;  // shared: each driver keeps its own episode state
  std::timed_mutex mutex_;
  // Whose context the cache holds, null = nobody's. Held, so that a closed session's driver,
  // whose background work may still use the models, ends only once another session takes
  // them from it (pausing it first) or the backbone ends.
  std::shared_ptr<Session> owner_;
  std::atomic<uint64_t> switches_{0};
};

}  // namespace edgevln::serve
