// EdgeVLN's JSON API against the real server: the session round trip, sessions sharing the
// backbone, limits, expiry, metrics and auth.
#include <atomic>

#include "serve-support.h"
#include "serve/metrics.h"
#include "sim/png-writer.h"

using namespace edgevln;
using nlohmann::json;

namespace {

httplib::Result post_json(httplib::Client& client, const std::string& path, const json& body) {
  return client.Post(path.c_str(), body.dump(), "application/json");
}

std::string create_session(httplib::Client& client, const std::string& instruction) {
  const auto result = post_json(client, "/v1/sessions", {{"instruction", instruction}});
  const json body = test::body_of(result);
  EXPECT_EQ(result->status, 201) << result->body;
  return body.value("session", "");
}

json step_request(int t) {
  return {{"rgb", test::base64(vision::encode_png(test::scene(t)))}};
}

json step(httplib::Client& client, const std::string& id, const json& request) {
  const auto result = post_json(client, "/v1/sessions/" + id + "/step", request);
  const json body = test::body_of(result);
  EXPECT_EQ(result->status, 200) << result->body;
  return body;
}

std::string metric_line(httplib::Client& client, const std::string& name) {
  const std::string page = client.Get("/metrics")->body;
  const size_t at = page.find("\n" + name + " ");
  if (at == std::string::npos) return "";
  return page.substr(at + 1, page.find('\n', at + 1) - at - 1);
}

}  // namespace

TEST(NativeApi, SessionRoundTripWithDepthPoseAndIntrinsics) {
  test::TestServer server;
  auto client = server.client();
  const std::string id = create_session(client, "Walk past the sofa and stop at the door.");
  ASSERT_FALSE(id.empty());

  // Step 0: PNG, raw float32 depth in metres, position + quaternion.
  json request = step_request(0);
  std::vector<float> depth(32 * 24, 2.5f);
  request["depth"] = {{"format", "f32_m"},
                      {"width", 32},
                      {"height", 24},
                      {"data", test::base64(std::string(reinterpret_cast<const char*>(depth.data()),
                                                        depth.size() * sizeof(float)))}};
  request["pose"] = {{"position", {0.0, 1.25, 0.0}}, {"quaternion", {0.0, 0.0, 0.0, 1.0}}};
  request["intrinsics"] = {{"fx", 20.0}, {"fy", 20.0}, {"cx", 16.0}, {"cy", 12.0}};
  json reply = step(client, id, request);
  EXPECT_EQ(reply["session"], id);
  EXPECT_EQ(reply["step"], 0);
  EXPECT_EQ(reply["generated"], true);
  EXPECT_EQ(reply["window_start"], true);
  ASSERT_TRUE(reply["chunk"].is_array());
  ASSERT_GE(reply["chunk"].size(), 1u);
  EXPECT_EQ(reply["action"], reply["chunk"][0]);
  EXPECT_TRUE(reply.contains("stop_rank") && reply["stop_rank"].is_null());
  EXPECT_GT(reply["ms"]["total"].get<double>(), 0.0);
  EXPECT_TRUE(reply["ms"].contains("vision") && reply["ms"].contains("prefill") &&
              reply["ms"].contains("decode"));

  // Step 1: JPEG, 16-bit PNG depth in millimetres, a 4x4 camera-to-world matrix.
  request = {{"rgb", test::base64(test::encode_jpeg(test::scene(1)))}};
  const auto png16 = sim::encode_png_gray16(32, 24, std::vector<uint16_t>(32 * 24, 2500));
  request["depth"] = {{"format", "png16_mm"},
                      {"data", test::base64(std::string(png16.begin(), png16.end()))}};
  request["pose"] = {{"camera_to_world", {1, 0, 0, 0, 0, 1, 0, 1.25, 0, 0, 1, 0, 0, 0, 0, 1}}};
  request["intrinsics"] = {{"fx", 20.0}, {"fy", 20.0}, {"cx", 16.0}, {"cy", 12.0}};
  reply = step(client, id, request);
  EXPECT_EQ(reply["step"], 1);
  if (!reply["generated"].get<bool>()) {
    EXPECT_EQ(reply["chunk"], json::array());
  }

  // An 8-bit PNG is no depth in millimetres: refused, naming what is expected.
  request["depth"] = {{"format", "png16_mm"},
                      {"data", test::base64(vision::encode_png(test::scene(2)))}};
  auto bad = post_json(client, "/v1/sessions/" + id + "/step", request);
  EXPECT_EQ(bad->status, 400);
  EXPECT_NE(bad->body.find("16-bit single-channel PNG"), std::string::npos) << bad->body;

  EXPECT_EQ(client.Delete(("/v1/sessions/" + id).c_str())->status, 200);
  const auto gone = post_json(client, "/v1/sessions/" + id + "/step", step_request(2));
  EXPECT_EQ(gone->status, 404);
  EXPECT_NE(gone->body.find("no session '" + id + "'"), std::string::npos) << gone->body;
  EXPECT_EQ(client.Delete(("/v1/sessions/" + id).c_str())->status, 404);
}

// Each session finds the KV cache as it left it: interleaved sessions give exactly the
// actions and text each gives alone, across window boundaries (window = 8 steps). With the
// pipelined strategy a session's background work runs only while it holds the cache, and how
// much of a prefix it prefilled before a call depends on timing, so positions are not compared.
void expect_interleaved_sessions_match_solo_runs(const DriverOptions& driver) {
  const bool pipelined = driver.strategy == DriverOptions::Strategy::Pipelined;
  test::TestServer server(test::test_server_options(), driver);
  auto client = server.client();
  const std::string a_text = "Walk past the sofa and stop at the door.";
  const std::string b_text = "Turn around, go down the hall and wait by the stairs.";
  const int steps = 20;
  const auto solo = [&](const std::string& instruction, int offset) {
    const std::string id = create_session(client, instruction);
    std::vector<json> out;
    for (int t = 0; t < steps; ++t) out.push_back(step(client, id, step_request(t + offset)));
    client.Delete(("/v1/sessions/" + id).c_str());
    return out;
  };
  const auto a_solo = solo(a_text, 0), b_solo = solo(b_text, 100);
  const std::string switches_before = metric_line(client, "edgevln_context_switches_total");

  const std::string a = create_session(client, a_text), b = create_session(client, b_text);
  for (int t = 0; t < steps; ++t) {
    for (const auto& [id, offset, expected] :
         {std::make_tuple(a, 0, &a_solo), std::make_tuple(b, 100, &b_solo)}) {
      const json reply = step(client, id, step_request(t + offset));
      const json& want = (*expected)[static_cast<size_t>(t)];
      EXPECT_EQ(reply["action"], want["action"]) << id << " step " << t;
      EXPECT_EQ(reply["generated"], want["generated"]) << id << " step " << t;
      EXPECT_EQ(reply.value("text", ""), want.value("text", "")) << id << " step " << t;
      if (!pipelined) {
        EXPECT_EQ(reply.value("prefill_tokens", 0), want.value("prefill_tokens", 0));
      }
    }
  }
  EXPECT_NE(metric_line(client, "edgevln_context_switches_total"), switches_before);
  const std::string parked = metric_line(client, "edgevln_parked_context_bytes");
  EXPECT_NE(parked, "edgevln_parked_context_bytes 0") << "one session's cache is parked";
  // A session closed while its next window's prefix may be in the works; the other goes on.
  for (int t = steps; t < steps + 4; ++t) step(client, a, step_request(t));
  EXPECT_EQ(client.Delete(("/v1/sessions/" + a).c_str())->status, 200);
  EXPECT_EQ(step(client, b, step_request(100 + steps)).value("step", -1), steps);
}

TEST(NativeApi, InterleavedSessionsMatchSoloRuns) {
  expect_interleaved_sessions_match_solo_runs(test::test_driver_options());
}

TEST(NativeApi, InterleavedPipelinedSessionsMatchSoloRuns) {
  DriverOptions driver = test::test_driver_options();
  driver.strategy = DriverOptions::Strategy::Pipelined;
  expect_interleaved_sessions_match_solo_runs(driver);
}

TEST(NativeApi, BadRequestsGetClearErrors) {
  auto options = test::test_server_options();
  options.max_image_side = 100;
  options.max_body_bytes = 256 * 1024;
  test::TestServer server(options);
  auto client = server.client();
  const std::string id = create_session(client, "Go.");
  const std::string path = "/v1/sessions/" + id + "/step";
  const auto expect_error = [&](const httplib::Result& result, int status,
                                const std::string& fragment) {
    ASSERT_TRUE(result);
    EXPECT_EQ(result->status, status) << result->body;
    const json body = json::parse(result->body, nullptr, false);
    ASSERT_TRUE(body.is_object() && body["error"].is_string()) << result->body;
    EXPECT_NE(body["error"].get<std::string>().find(fragment), std::string::npos) << result->body;
  };

  // /eval_vln
  auto parts = test::go2_request(test::scene(0), true);
  parts[0].content = std::string("\xFF\xD8\xFF\xE0 not really a jpeg", 22);
  expect_error(client.Post("/eval_vln", parts), 400, "file 'image'");
  parts = test::go2_request(test::scene(0, 120, 80), true);
  expect_error(client.Post("/eval_vln", parts), 400, "100 pixel limit");
  parts = test::go2_request(test::scene(0), true);
  expect_error(client.Post("/eval_vln", {parts[1]}), 400, "missing file 'image'");
  expect_error(client.Post("/eval_vln", {parts[0]}), 400, "missing form field 'json'");
  parts[1].content = R"({"reset": "yes"})";
  expect_error(client.Post("/eval_vln", parts), 400, "'reset' must be true or false");
  parts[1].content = "{reset";
  expect_error(client.Post("/eval_vln", parts), 400, "not valid JSON");
  expect_error(client.Post("/eval_vln", R"({"reset": true})", "application/json"), 415,
               "multipart/form-data");

  // JSON API
  expect_error(client.Post(path.c_str(), "rgb=...", "text/plain"), 415, "application/json");
  expect_error(client.Post(path.c_str(), "[1, 2]", "application/json"), 400, "JSON object");
  expect_error(post_json(client, path, json::object()), 400, "missing field 'rgb'");
  expect_error(post_json(client, path, {{"rgb", "***"}}), 400, "rgb: not base64");
  expect_error(post_json(client, path, {{"rgb", test::base64("not an image")}}), 400, "rgb");
  json request = step_request(0);
  request["depth"] = {{"format", "f32_m"}, {"width", 4}, {"height", 4}, {"data", "AAAA"}};
  expect_error(post_json(client, path, request), 400, "expected 64");
  request["depth"] = {{"format", "exr"}, {"data", "AAAA"}};
  expect_error(post_json(client, path, request), 400, "depth.format");
  request.erase("depth");
  request["pose"] = {{"position", {0, 0, 0}}};
  expect_error(post_json(client, path, request), 400, "missing field 'quaternion'");
  request["pose"] = {{"camera_to_world", {1, 0, 0}}};
  expect_error(post_json(client, path, request), 400, "array of 16 numbers");
  request.erase("pose");
  request["intrinsics"] = {{"fx", -1}, {"fy", 1}, {"cx", 0}, {"cy", 0}};
  expect_error(post_json(client, path, request), 400, "positive");
  expect_error(post_json(client, "/v1/sessions/nobody/step", step_request(0)), 404,
               "no session 'nobody'");
  expect_error(post_json(client, "/v1/sessions", {{"instruction", ""}}), 400, "instruction");
  expect_error(client.Get("/v1/nowhere"), 404, "no route GET /v1/nowhere");
  expect_error(post_json(client, path, {{"rgb", std::string(300 * 1024, 'A')}}), 413,
               "--max-body-bytes");

  // Still serving, and every refusal counted by kind.
  EXPECT_EQ(step(client, id, step_request(0))["step"], 0);
  EXPECT_NE(metric_line(client, "edgevln_errors_total{kind=\"bad_request\"}"), "");
  EXPECT_EQ(metric_line(client, "edgevln_errors_total{kind=\"payload_too_large\"}"),
            "edgevln_errors_total{kind=\"payload_too_large\"} 1");
  EXPECT_EQ(metric_line(client, "edgevln_errors_total{kind=\"unknown_session\"}"),
            "edgevln_errors_total{kind=\"unknown_session\"} 1");
}

TEST(NativeApi, SessionLimitAndIdleTimeout) {
  auto options = test::test_server_options();
  options.max_sessions = 2;
  options.session_timeout_s = 0.4;
  test::TestServer server(options);
  auto client = server.client();
  const std::string a = create_session(client, "One."), b = create_session(client, "Two.");
  const auto third = post_json(client, "/v1/sessions", {{"instruction", "Three."}});
  EXPECT_EQ(third->status, 429) << third->body;
  EXPECT_NE(third->body.find("--max-sessions"), std::string::npos);
  std::this_thread::sleep_for(std::chrono::milliseconds(900));
  EXPECT_EQ(post_json(client, "/v1/sessions/" + a + "/step", step_request(0))->status, 404);
  EXPECT_EQ(metric_line(client, "edgevln_sessions_expired_total"),
            "edgevln_sessions_expired_total 2");
  EXPECT_FALSE(create_session(client, "Three.").empty());
  EXPECT_EQ(test::body_of(client.Get("/health"))["sessions"], 1);
}

TEST(NativeApi, MetricsArePrometheusText) {
  test::TestServer server;
  auto client = server.client();
  const std::string id = create_session(client, "Go to the door.");
  for (int t = 0; t < 3; ++t) step(client, id, step_request(t));
  const auto page = client.Get("/metrics");
  ASSERT_TRUE(page);
  EXPECT_EQ(page->get_header_value("Content-Type"), "text/plain; version=0.0.4");
  EXPECT_EQ(metric_line(client, "edgevln_steps_total"), "edgevln_steps_total 3");
  for (const char* fragment :
       {"# TYPE edgevln_step_seconds histogram", "edgevln_step_seconds_bucket{le=\"+Inf\"} 3",
        "edgevln_step_seconds_count 3", "edgevln_generations_total ",
        "edgevln_phase_seconds_total{phase=\"prefill\"}",
        "edgevln_request_seconds_bucket{route=\"/v1/sessions/{id}/step\",le=\"+Inf\"} 3",
        "edgevln_responses_total{route=\"/v1/sessions\",status=\"201\"} 1", "edgevln_sessions 1",
        "edgevln_resident_bytes ", "# TYPE edgevln_power_mode_info gauge",
        "edgevln_power_mode_info{id=\"", "edgevln_clock_hertz{domain=\"cpu_max\"} ",
        "edgevln_clock_hertz{domain=\"emc\"} "})
    EXPECT_NE(page->body.find(fragment), std::string::npos) << fragment << "\n" << page->body;
}

TEST(NativeApi, MetricsCarryThePowerModeAndClocksOrSayUnknown) {
  serve::Gauges board;
  board.power_mode.mode_id = 2;
  board.power_mode.mode_name = "MAXN_SUPER";
  board.power_mode.cpu_governor = "schedutil";
  board.power_mode.cpu_min_hz = board.power_mode.cpu_max_hz = 1728000000;
  board.power_mode.gpu_hz = 1173000000;
  const std::string page = serve::Metrics().render(board);
  for (const char* line :
       {"edgevln_power_mode_info{id=\"2\",name=\"MAXN_SUPER\",cpu_governor=\"schedutil\"} 1\n",
        "edgevln_clock_hertz{domain=\"cpu_max\"} 1.728e+09\n",
        "edgevln_clock_hertz{domain=\"gpu\"} 1.173e+09\n",
        "edgevln_clock_hertz{domain=\"emc\"} NaN\n"})
    EXPECT_NE(page.find(line), std::string::npos) << line << page;
  const std::string unknown = serve::Metrics().render(serve::Gauges{});
  EXPECT_NE(unknown.find("edgevln_power_mode_info{id=\"unknown\",name=\"unknown\","
                         "cpu_governor=\"unknown\"} 1\n"),
            std::string::npos)
      << unknown;
}

TEST(NativeApi, ConcurrentClientsAreServedInTurn) {
  auto options = test::test_server_options();
  options.max_sessions = 8;
  test::TestServer server(options);
  const int clients = 4, steps = 6;
  std::atomic<int> ok{0};
  std::vector<std::thread> threads;
  for (int c = 0; c < clients; ++c)
    threads.emplace_back([&, c] {
      auto client = server.client();
      const std::string id = create_session(client, "Client " + std::to_string(c) + " goes.");
      for (int t = 0; t < steps; ++t) ok += step(client, id, step_request(t + c))["step"] == t;
    });
  threads.emplace_back([&] {
    auto client = server.client();
    for (int t = 0; t < steps; ++t)
      ok += client.Post("/eval_vln", test::go2_request(test::scene(t), t == 0))->status == 200;
  });
  for (auto& thread : threads) thread.join();
  EXPECT_EQ(ok.load(), (clients + 1) * steps);
  auto client = server.client();
  EXPECT_EQ(test::body_of(client.Get("/health"))["sessions"], clients + 1);
}

TEST(NativeApi, BearerTokenGuardsEverythingButHealth) {
  auto options = test::test_server_options();
  options.host = "0.0.0.0";
  EXPECT_THROW(serve::check_server_options(options), Error);
  try {
    serve::check_server_options(options);
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--token"), std::string::npos) << e.what();
  }
  options.no_auth = true;
  EXPECT_NO_THROW(serve::check_server_options(options));
  options.token = "s3cret";
  EXPECT_THROW(serve::check_server_options(options), Error);  // both
  options.no_auth = false;
  options.host = "127.0.0.1";
  test::TestServer server(options);
  auto client = server.client();
  EXPECT_EQ(client.Get("/health")->status, 200);
  auto denied = post_json(client, "/v1/sessions", {{"instruction", "Go."}});
  EXPECT_EQ(denied->status, 401);
  EXPECT_NE(denied->body.find("Authorization: Bearer"), std::string::npos);
  EXPECT_EQ(client.Get("/metrics")->status, 401);
  client.set_bearer_token_auth("wrong");
  EXPECT_EQ(client.Post("/eval_vln", test::go2_request(test::scene(0), true))->status, 401);
  client.set_bearer_token_auth("s3cret");
  EXPECT_EQ(client.Post("/eval_vln", test::go2_request(test::scene(0), true))->status, 200);
  EXPECT_EQ(metric_line(client, "edgevln_errors_total{kind=\"unauthorized\"}"),
            "edgevln_errors_total{kind=\"unauthorized\"} 3");
}
