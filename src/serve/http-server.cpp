#include "serve/http-server.h"

#include <httplib.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cmath>
#include <thread>

#include "common/elapsed.h"
#include "driver/step-json.h"
#include "serve/http-error.h"
#include "serve/metrics.h"
#include "serve/request-decoding.h"
#include "serve/session-registry.h"
#include "serve/shared-backbone.h"
#include "telemetry/memory-usage.h"

namespace edgevln::serve {

namespace {

using nlohmann::json;
using std::chrono::milliseconds;

// /eval_vln's one implicit episode lives in the registry under this id.
const char* const kStreamVlnSession = "eval_vln";

bool is_loopback(const std::string& host) {
  return host == "localhost" || host == "::1" || host.rfind("127.", 0) == 0;
}

milliseconds to_ms(double seconds) {
  return milliseconds(static_cast<int64_t>(seconds * 1000));
}

// Constant-time comparison, so the token cannot be guessed byte by byte from timings.
bool same_secret(const std::string& a, const std::string& b) {
  unsigned char diff = a.size() == b.size() ? 0 : 1;
  for (size_t i = 0; i < a.size(); ++i)
    diff |= static_cast<unsigned char>(a[i] ^ (i < b.size() ? b[i] : 0));
  return diff == 0;
}

void reply_json(httplib::Response& res, int status, const json& body) {
  res.status = status;
  res.set_content(body.dump(), "application/json");
}

bool content_type_is(const httplib::Request& req, const std::string& type) {
  return req.get_header_value("Content-Type").rfind(type, 0) == 0;
}

// The kind of error httplib answered by itself (before any route ran).
std::string httplib_error_kind(int status) {
  switch (status) {
    case 400:
      return "bad_request";
    case 404:
      return "not_found";
    case 405:
      return "method_not_allowed";
    case 413:
      return "payload_too_large";
    case 414:
      return "uri_too_long";
    default:
      return "http_" + std::to_string(status);
  }
}

std::string httplib_error_message(const httplib::Request& req, int status, size_t max_body) {
  switch (status) {
    case 404:
      return "no route " + req.method + " " + req.path + " (docs/serving.md lists them)";
    case 413:
      return "request body larger than " + std::to_string(max_body) + " bytes (--max-body-bytes)";
    case 400:
      return "malformed HTTP request";
    default:
      return "HTTP error " + std::to_string(status);
  }
}

// Refuses an instruction longer than the server takes, before any session holds it.
const std::string& bounded_instruction(const std::string& text, size_t max_bytes,
                                       const std::string& where) {
  if (text.size() > max_bytes)
    throw HttpError(413, "payload_too_large",
                    where + ": the instruction is " + std::to_string(text.size()) +
                        " bytes, more than --max-instruction-bytes " + std::to_string(max_bytes));
  return text;
}

}  // namespace

void check_server_options(const ServerOptions& o) {
  if (!o.token.empty() && o.no_auth) throw Error("serve: --token and --no-auth exclude each other");
  if (!is_loopback(o.host) && o.token.empty() && !o.no_auth)
    throw Error("serve: --host " + o.host +
                " is not a loopback address: pass --token T (clients then send "
                "'Authorization: Bearer T') or --no-auth to serve without authentication");
  if (o.port < 0 || o.port > 65535) throw Error("serve: --port must be in 0..65535");
  if (o.instruction.size() > o.max_instruction_bytes)
    throw Error("serve: --instruction is " + std::to_string(o.instruction.size()) +
                " bytes, more than --max-instruction-bytes " +
                std::to_string(o.max_instruction_bytes));
  if (o.max_image_side < 1 || o.max_body_bytes < 1 || o.max_instruction_bytes < 1 ||
      o.threads < 1 || o.read_timeout_s <= 0 || o.write_timeout_s <= 0 || o.queue_timeout_s <= 0)
    throw Error(
        "serve: --max-image-side, --max-body-bytes, --max-instruction-bytes, --threads and the "
        "timeouts must be > 0");
}

struct Server::Impl {
  Impl(VisionEncoder& vision, LanguageModel& llm, const DriverOptions& driver_options,
       const ServerOptions& server_options, const StopHead* stop_head)
      : options(server_options),
        backbone(vision, llm, driver_options, stop_head),
        sessions(options.max_sessions, to_ms(options.session_timeout_s),
                 [this](size_t n) { metrics.count_sessions_expired(n); }) {}

  void routes();
  template <class F>
  void handle(const std::string& route, httplib::Response& res, F&& body);
  httplib::Server::HandlerResponse admit(const httplib::Request& req, httplib::Response& res);
  httplib::Server::HandlerResponse fill_error(const httplib::Request& req, httplib::Response& res);

  std::shared_ptr<Session> open_session(const std::string& instruction, const std::string& id);
  void eval_vln(const httplib::Request& req, httplib::Response& res);
  void create_session(const httplib::Request& req, httplib::Response& res);
  void step_session(const httplib::Request& req, httplib::Response& res);

  ServerOptions options;
  Metrics metrics;
  SharedBackbone backbone;
  SessionRegistry sessions;
  httplib::Server http;
  std::atomic<bool> running{false}, stop_requested{false};
};

template <class F>
void Server::Impl::handle(const std::string& route, httplib::Response& res, F&& body) {
  const auto start = Clock::now();
  try {
    body();
  } catch (const HttpError& e) {
    metrics.count_error(e.kind());
    reply_json(res, e.status(), {{"error", e.what()}});
  } catch (const std::exception& e) {
    metrics.count_error("internal");
    reply_json(res, 500, {{"error", e.what()}});
  }
  metrics.count_request(route, res.status, ms_since(start) / 1000.0);
}

httplib::Server::HandlerResponse Server::Impl::admit(const httplib::Request& req,
                                                     httplib::Response& res) {
  // Before the body is read: --max-body-bytes bounds what the server holds, so a body must
  // state its length and come uncompressed (a decoded or chunked body would escape the limit).
  const std::string encoding = req.get_header_value("Content-Encoding");
  if (!encoding.empty() && encoding != "identity") {
    metrics.count_error("unsupported_media_type");
    res.set_header("Connection", "close");  // the unread body must not be taken for a request
    reply_json(res, 415,
               {{"error", "Content-Encoding " + encoding +
                              " is not taken: send the body uncompressed (--max-body-bytes "
                              "bounds the bytes the server holds)"}});
    return httplib::Server::HandlerResponse::Handled;
  }
  std::string transfer = req.get_header_value("Transfer-Encoding");
  std::transform(transfer.begin(), transfer.end(), transfer.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (transfer.find("chunked") != std::string::npos) {
    metrics.count_error("length_required");
    res.set_header("Connection", "close");
    reply_json(res, 411,
               {{"error",
                 "chunked request bodies are not taken: send Content-Length "
                 "(at most --max-body-bytes)"}});
    return httplib::Server::HandlerResponse::Handled;
  }
  if (options.token.empty() || req.path == "/health")
    return httplib::Server::HandlerResponse::Unhandled;
  if (same_secret(req.get_header_value("Authorization"), "Bearer " + options.token))
    return httplib::Server::HandlerResponse::Unhandled;
  metrics.count_error("unauthorized");
  res.set_header("WWW-Authenticate", "Bearer");
  reply_json(res, 401, {{"error", "missing or wrong 'Authorization: Bearer <token>' header"}});
  return httplib::Server::HandlerResponse::Handled;
}

// httplib's own refusals (unknown route, body too large, bad request line) carry no body:
// give them the same JSON shape as every other error.
httplib::Server::HandlerResponse Server::Impl::fill_error(const httplib::Request& req,
                                                          httplib::Response& res) {
  if (!res.body.empty()) return httplib::Server::HandlerResponse::Unhandled;
  metrics.count_error(httplib_error_kind(res.status));
  reply_json(res, res.status,
             {{"error", httplib_error_message(req, res.status, options.max_body_bytes)}});
  return httplib::Server::HandlerResponse::Handled;
}

std::shared_ptr<Session> Server::Impl::open_session(const std::string& instruction,
                                                    const std::string& id) {
  auto session = std::make_shared<Session>();
  session->instruction = instruction;
  session->driver = backbone.create_driver(instruction, to_ms(options.queue_timeout_s));
  sessions.add(session, id);
  metrics.count_session_created();
  return session;
}

// StreamVLN's real-robot route. One request = one model call: the driver steps through the
// whole chunk on the uploaded frame and the reply is that chunk; after a STOP every request
// gets [0] until one resets (docs/serving.md, "/eval_vln").
void Server::Impl::eval_vln(const httplib::Request& req, httplib::Response& res) {
  if (!req.is_multipart_form_data())
    throw HttpError(415, "unsupported_media_type",
                    "/eval_vln expects multipart/form-data with a file 'image' (JPEG) and a "
                    "field 'json', got Content-Type '" +
                        req.get_header_value("Content-Type") + "'");
  if (!req.has_file("image")) throw bad_request("/eval_vln: missing file 'image' (a JPEG)");
  if (!req.has_file("json"))
    throw bad_request("/eval_vln: missing form field 'json' ({\"reset\": true|false})");
  const auto request =
      decode_streamvln_request(req.get_file_value("image").content,
                               req.get_file_value("json").content, options.max_image_side);
  auto session = sessions.find(kStreamVlnSession);
  const auto require = [this](const std::string& instruction) {
    if (instruction.empty())
      throw bad_request(
          "/eval_vln: no instruction: start the server with --instruction or send "
          "{\"reset\": true, \"instruction\": \"...\"}");
    return bounded_instruction(instruction, options.max_instruction_bytes, "/eval_vln");
  };
  bool fresh = false;
  if (!session) {
    session =
        open_session(require(request.instruction.value_or(options.instruction)), kStreamVlnSession);
    fresh = true;
  }
  auto lease = backbone.acquire(session, to_ms(options.queue_timeout_s));
  if (!fresh && request.reset) {
    session->instruction = require(request.instruction.value_or(options.instruction));
    session->driver->reset(session->instruction);
    session->stopped = false;
  } else if (!fresh && request.instruction && *request.instruction != session->instruction) {
    throw HttpError(409, "conflict",
                    "/eval_vln: a new instruction starts a new episode: send it with "
                    "\"reset\": true");
  }
  json actions = json::array();
  if (session->stopped) {
    actions.push_back(0);
  } else {
    Observation observation;
    observation.rgb = request.rgb;
    size_t remaining = 1;
    while (remaining > 0 && !session->stopped) {
      const StepResult step = session->driver->step(observation);
      metrics.count_step(step);
      if (step.stop_head_fired) {  // the head's STOP replaces the chunk
        actions.push_back(static_cast<int>(Action::Stop));
        remaining = 1;
      } else if (step.generated) {
        for (Action a : step.chunk) actions.push_back(static_cast<int>(a));
        remaining = step.chunk.size();
      }
      --remaining;
      session->stopped = step.action == Action::Stop;
    }
  }
  sessions.touch(*session);
  reply_json(res, 200, {{"action", actions}});
}

void Server::Impl::create_session(const httplib::Request& req, httplib::Response& res) {
  if (!content_type_is(req, "application/json"))
    throw HttpError(415, "unsupported_media_type",
                    "POST /v1/sessions expects Content-Type application/json");
  const json body = parse_json_object(req.body, "POST /v1/sessions body");
  const auto it = body.find("instruction");
  if (it == body.end() || !it->is_string() || it->get<std::string>().empty())
    throw bad_request("POST /v1/sessions: expected {\"instruction\": \"<non-empty text>\"}");
  const auto session =
      open_session(bounded_instruction(it->get<std::string>(), options.max_instruction_bytes,
                                       "POST /v1/sessions"),
                   "");
  reply_json(res, 201, {{"session", session->id}, {"instruction", session->instruction}});
}

void Server::Impl::step_session(const httplib::Request& req, httplib::Response& res) {
  const std::string id = req.matches[1];
  auto session = sessions.find(id);
  if (!session)
    throw HttpError(404, "unknown_session",
                    "no session '" + id + "' (never created, deleted, or closed after " +
                        "--session-timeout idle)");
  if (!content_type_is(req, "application/json"))
    throw HttpError(415, "unsupported_media_type",
                    "POST /v1/sessions/{id}/step expects Content-Type application/json");
  const Observation observation =
      decode_step_request(parse_json_object(req.body, "step request body"), options.max_image_side);
  auto lease = backbone.acquire(session, to_ms(options.queue_timeout_s));
  const StepResult step = session->driver->step(observation);
  metrics.count_step(step);
  sessions.touch(*session);
  json reply = driver::step_json(step);
  reply["session"] = id;
  if (!step.generated) reply["chunk"] = json::array();
  if (!reply.contains("stop_rank")) reply["stop_rank"] = nullptr;  // no head, or no model call
  reply_json(res, 200, reply);
}

void Server::Impl::routes() {
  http.set_pre_routing_handler(
      [this](const httplib::Request& req, httplib::Response& res) { return admit(req, res); });
  http.set_error_handler(httplib::Server::HandlerWithResponse(
      [this](const httplib::Request& req, httplib::Response& res) {
        return fill_error(req, res);
      }));
  http.Get("/health", [this](const httplib::Request&, httplib::Response& res) {
    handle("/health", res, [&] {
      reply_json(res, 200,
                 {{"status", "ok"},
                  {"sessions", sessions.size()},
                  {"max_sessions", sessions.max_sessions()}});
    });
  });
  http.Get("/metrics", [this](const httplib::Request&, httplib::Response& res) {
    handle("/metrics", res, [&] {
      Gauges gauges;
      gauges.sessions = sessions.size();
      gauges.parked_context_bytes = sessions.parked_context_bytes();
      gauges.context_switches = backbone.context_switches();
      gauges.resident_bytes = telemetry::read_process_memory().rss_bytes;
      gauges.power_mode = telemetry::read_power_mode();
      res.set_content(metrics.render(gauges), "text/plain; version=0.0.4");
      res.status = 200;
    });
  });
  http.Post("/eval_vln", [this](const httplib::Request& req, httplib::Response& res) {
    handle("/eval_vln", res, [&] { eval_vln(req, res); });
  });
  http.Post("/v1/sessions", [this](const httplib::Request& req, httplib::Response& res) {
    handle("/v1/sessions", res, [&] { create_session(req, res); });
  });
  http.Post(R"(/v1/sessions/([^/]+)/step)",
            [this](const httplib::Request& req, httplib::Response& res) {
              handle("/v1/sessions/{id}/step", res, [&] { step_session(req, res); });
            });
  http.Delete(R"(/v1/sessions/([^/]+))",
              [this](const httplib::Request& req, httplib::Response& res) {
                handle("/v1/sessions/{id}", res, [&] {
                  const std::string id = req.matches[1];
                  if (!sessions.remove(id))
                    throw HttpError(404, "unknown_session", "no session '" + id + "'");
                  reply_json(res, 200, {{"deleted", id}});
                });
              });
}

Server::Server(VisionEncoder& vision, LanguageModel& llm, const DriverOptions& driver_options,
               const ServerOptions& options, const StopHead* stop_head) {
  check_server_options(options);
  impl_ = std::make_unique<Impl>(vision, llm, driver_options, options, stop_head);
  auto& http = impl_->http;
  const auto micro = [](double s) { return static_cast<time_t>(s * 1e6) % 1000000; };
  http.set_read_timeout(static_cast<time_t>(options.read_timeout_s), micro(options.read_timeout_s));
  http.set_write_timeout(static_cast<time_t>(options.write_timeout_s),
                         micro(options.write_timeout_s));
  http.set_payload_max_length(options.max_body_bytes);
  // An idle keep-alive connection, or one stalled after a failed request, goes as soon.
  http.set_keep_alive_timeout(static_cast<time_t>(std::ceil(options.read_timeout_s)));
  const size_t threads = static_cast<size_t>(options.threads);
  http.new_task_queue = [threads] { return new httplib::ThreadPool(threads); };
  impl_->routes();
}

Server::~Server() = default;

int Server::bind() {
  const auto& o = impl_->options;
  const int port = o.port == 0 ? impl_->http.bind_to_any_port(o.host)
                               : (impl_->http.bind_to_port(o.host, o.port) ? o.port : -1);
  if (port < 0)
    throw Error("serve: cannot listen on " + o.host + ":" + std::to_string(o.port) +
                " (address in use or not local)");
  return port;
}

// httplib's stop() does nothing before its accept loop runs, so a stop() racing with run()
// either keeps run() from starting the loop or waits until the loop is there to be stopped.
void Server::run() {
  impl_->running = true;
  if (!impl_->stop_requested) impl_->http.listen_after_bind();
  impl_->running = false;
}

void Server::stop() {
  impl_->stop_requested = true;
  while (impl_->running && !impl_->http.is_running()) std::this_thread::yield();
  impl_->http.stop();
}

}  // namespace edgevln::serve
