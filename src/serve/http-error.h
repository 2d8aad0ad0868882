// An error a request caused, with the HTTP status and the metrics kind it is answered with.
#pragma once

#include <edgevln/edgevln.h>

#include <string>

namespace edgevln::serve {

class HttpError : public Error {
 public:
  HttpError(int status, std::string kind, const std::string& message)
      : Error(message), status_(status), kind_(std::move(kind)) {}
  int status() const { return status_; }
  const std::string& kind() const { return kind_; }  // label of edgevln_errors_total

 private:
  int status_;
  std::string kind_;
};

inline HttpError bad_request(const std::string& message) {
  return HttpError(400, "bad_request", message);
}

}  // namespace edgevln::serve
