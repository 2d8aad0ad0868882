#include "serve/shared-backbone.h"

#include "serve/http-error.h"

namespace edgevln::serve {

SharedBackbone::SharedBackbone(VisionEncoder& vision, LanguageModel& llm,
                               const DriverOptions& options, const StopHead* stop_head)
    : vision_(vision), llm_(llm), options_(options), stop_head_(stop_head) {}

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
  const auto owner = owner_.lock();
  if (owner != session) {
    if (owner) {
      owner->parked_context = llm_.save_context();
      owner->parked_bytes = owner->parked_context.size();
    }
    owner_.reset();  // until the restore succeeds the cache is nobody's
    llm_.restore_context(session->parked_context);
    std::vector<uint8_t>().swap(session->parked_context);
    session->parked_bytes = 0;
    owner_ = session;
    ++switches_;
  }
  return Lease(std::move(held), session);
}

std::unique_ptr<Driver> SharedBackbone::create_driver(const std::string& instruction,
                                                      std::chrono::milliseconds wait) {
  auto held = lock(wait);
  auto driver = Driver::create(vision_, llm_, options_, stop_head_);
  driver->reset(instruction);
  return driver;
}

}  // namespace edgevln::serve
