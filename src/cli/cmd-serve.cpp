// `edgevln serve`: one backbone behind StreamVLN's /eval_vln and EdgeVLN's JSON API
// (docs/serving.md). SIGINT and SIGTERM stop it cleanly.
#include <pthread.h>
#include <signal.h>

#include <atomic>
#include <cstdio>
#include <thread>

#include "cli/commands.h"
#include "cli/model-options.h"
#include "serve/http-server.h"

namespace edgevln::cli {

void add_serve_command(CLI::App& app) {
  auto* cmd = app.add_subcommand("serve", "Serve the driver over HTTP (StreamVLN /eval_vln, /v1)");
  auto args = std::make_shared<ModelArgs>();
  auto o = std::make_shared<serve::ServerOptions>();
  add_model_options(cmd, *args, true);
  cmd->add_option("--host", o->host, "address to listen on")->capture_default_str();
  cmd->add_option("--port", o->port, "TCP port (0 = any free port, printed)")
      ->capture_default_str();
  cmd->add_option("--token", o->token, "require 'Authorization: Bearer TOKEN'");
  cmd->add_flag("--no-auth", o->no_auth, "serve a non-loopback address without a token");
  cmd->add_option("--instruction", o->instruction,
                  "/eval_vln's instruction unless a request sends one");
  cmd->add_option("--max-body-bytes", o->max_body_bytes, "largest request body")
      ->capture_default_str();
  cmd->add_option("--max-image-side", o->max_image_side, "largest image side, pixels")
      ->capture_default_str();
  cmd->add_option("--max-instruction-bytes", o->max_instruction_bytes,
                  "longest instruction a request may send, bytes (UTF-8)")
      ->capture_default_str();
  cmd->add_option("--max-sessions", o->max_sessions, "open sessions at most (/eval_vln's included)")
      ->capture_default_str();
  cmd->add_option("--session-timeout", o->session_timeout_s, "close a session idle this long, s")
      ->capture_default_str();
  cmd->add_option("--read-timeout", o->read_timeout_s, "socket read timeout, s")
      ->capture_default_str();
  cmd->add_option("--write-timeout", o->write_timeout_s, "socket write timeout, s")
      ->capture_default_str();
  cmd->add_option("--queue-timeout", o->queue_timeout_s,
                  "longest wait for the shared backbone before 503, s")
      ->capture_default_str();
  cmd->add_option("--http-threads", o->threads, "connections served at once")
      ->capture_default_str();
  cmd->callback([args, o] {
    serve::check_server_options(*o);  // refuse an unsafe bind before loading anything
    const DriverOptions options = driver_options(*args);
    // Every thread started from here on inherits the blocked signals; one thread waits.
    sigset_t stop_signals, previous;
    sigemptyset(&stop_signals);
    sigaddset(&stop_signals, SIGINT);
    sigaddset(&stop_signals, SIGTERM);
    pthread_sigmask(SIG_BLOCK, &stop_signals, &previous);
    struct RestoreMask {
      sigset_t* mask;
      ~RestoreMask() { pthread_sigmask(SIG_SETMASK, mask, nullptr); }
    } restore{&previous};

    auto models = load_models(*args);
    serve::Server server(*models.vision, *models.llm, options, *o, models.stop_head.get());
    const int port = server.bind();
    std::printf("edgevln serve: listening on http://%s:%d\n", o->host.c_str(), port);
    std::printf("edgevln serve: answer decoding: %s\n", decoding_summary(options).c_str());
    std::printf("edgevln serve: stop head: %s\n",
                stop_head_summary(models.stop_head.get(), options).c_str());
    std::fflush(stdout);
    std::atomic<bool> signalled{false};
    std::thread waiter([&] {
      int signal = 0;
      sigwait(&stop_signals, &signal);
      signalled = true;
      server.stop();
    });
    server.run();
    if (!signalled) pthread_kill(waiter.native_handle(), SIGTERM);  // wake the waiter
    waiter.join();
    std::printf("edgevln serve: stopped\n");
  });
}

}  // namespace edgevln::cli
