#include "serve/shared-backbone.h"

#include "serve/http-error.h"

namespace edgevln::serve {

SharedBackbone::SharedBackbone(VisionEncoder& vision, LanguageModel& llm,
                               const DriverOptions& options, const StopHead* stop_head)
    : vision_(vision), llm_(llm), options_(options), stop_head_(stop_head) {
  // One calibration of the redo bound for every session: a driver created later must not
  // probe the LLM, whose cache then holds a session's context.
  options_.redo_margin = Driver::create(vision, llm, options, stop_head)->options().redo_margin;
}

std::unique_lock<std::timed_mutex> SharedBackbone::lock(std::chrono::milliseconds wait) {
  std::unique_lock<std::timed_mutex> lock(mutex_, std::defer_lock);
  if (!lock.try_lock_for(wait))
    throw HttpError(503, "busy",
                    "the backbone stayed busy with other sessions for " +
                        std::to_string(wait.count()) + " ms (--queue-timeout): retry later");
  return lock;
}

SharedBackbone::Lease SharedBackbone::acquire(const std::shared_ptr<Session>& session,
                                              std::chrono::milliseconds wait) {
  auto held = lock(wait);
  if (owner_ != session) {
    if (owner_) {
      owner_->driver->pause_background();
      owner_->parked_context = llm_.save_context();
      owner_->parked_bytes = owner_->parked_context.size();
    }
    owner_.reset();  // until the restore succeeds the cache is nobody's
    llm_.restore_context(session->parked_context);
    std::vector<uint8_t>().swap(session->parked_context);
    session->parked_bytes = 0;
    owner_ = session;
    session->driver->resume_background();
    ++switches_;
  }
  return Lease(std::move(held), session);
}

std::unique_ptr<Driver> SharedBackbone::create_driver(const std::string& instruction,
                                                      std::chrono::milliseconds wait) {
  auto held = lock(wait);
  auto driver = Driver::create(vision_, llm_, options_, stop_head_);
  // The cache is another session's: the new driver's background work waits for its lease.
  driver->pause_background();
  driver->reset(instruction);
  return driver;
}

}  // namespace edgevln::serve
