// `edgevln serve`: StreamVLN's /eval_vln route and EdgeVLN's JSON API over one shared
// backbone (docs/serving.md, docs/openapi.yaml).
#pragma once

#include <edgevln/edgevln.h>

#include <memory>
#include <string>

namespace edgevln::serve {

struct ServerOptions {
  std::string host = "127.0.0.1";
  int port = 5801;          // StreamVLN's; 0 = any free port (bind() returns it)
  std::string token;        // required bearer token; empty = none
  bool no_auth = false;     // allow a non-loopback host without a token
  std::string instruction;  // /eval_vln's instruction unless a request names one
  size_t max_body_bytes = 16u << 20;  // as held: bodies come uncompressed, with Content-Length
  // R2R instructions are a few hundred bytes; a longer one would not fit the KV cache.
  size_t max_instruction_bytes = 4096;
  int max_image_side = 4096;  // pixels, RGB and depth
  size_t max_sessions = 4;    // /eval_vln's session included
  double session_timeout_s = 600;
  double read_timeout_s = 10, write_timeout_s = 10;
  double queue_timeout_s = 60;  // longest wait for the shared backbone
  int threads = 8;              // connections served at once
};

// Throws Error when the options are unsafe or inconsistent: a non-loopback host needs a
// token unless no_auth is set, token and no_auth exclude each other, and --instruction must
// fit --max-instruction-bytes.
void check_server_options(const ServerOptions& options);

class Server {
 public:
  // The models (and the stop head) must outlive the server; every session gets a driver with
  // `driver_options` and the stop head, when there is one.
  Server(VisionEncoder& vision, LanguageModel& llm, const DriverOptions& driver_options,
         const ServerOptions& options, const StopHead* stop_head = nullptr);
  ~Server();

  int bind();  // the port bound; throws Error when the address cannot be bound
  void run();  // serves until stop()
  void stop();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace edgevln::serve
