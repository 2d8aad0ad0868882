// POST /eval_vln against the real server: requests built as StreamVLN's Go2 client builds
// them, its reset and terminate rules, and the BGR wire detail.
#include "serve-support.h"
#include "serve/request-decoding.h"

using namespace edgevln;
using nlohmann::json;

namespace {

std::vector<int> actions_of(const httplib::Result& result) {
  const json body = test::body_of(result);
  EXPECT_EQ(result->status, 200) << result->body;
  std::vector<int> actions;
  for (const auto& a : body.at("action")) actions.push_back(a.get<int>());
  return actions;
}

}  // namespace

TEST(StreamVlnRoute, Go2ClientRequestGetsAWholeChunk) {
  test::TestServer server;
  auto client = server.client();
  const auto result = client.Post("/eval_vln", test::go2_request(test::scene(0), true));
  ASSERT_TRUE(result);
  EXPECT_EQ(result->get_header_value("Content-Type"), "application/json");
  const auto actions = actions_of(result);
  ASSERT_GE(actions.size(), 1u);
  ASSERT_LE(actions.size(), 4u);  // --max-chunk of the test driver
  for (int a : actions) EXPECT_TRUE(a >= 0 && a <= 3) << a;
}

// The reply of each request is the chunk the driver would give for the same frames fed one
// step per action, and a reset starts the episode over.
TEST(StreamVlnRoute, OneRequestAdvancesOneChunkAndResetRestarts) {
  test::TestServer server;
  auto client = server.client();
  std::vector<std::vector<int>> replies;
  for (int t = 0; t < 6; ++t)
    replies.push_back(
        actions_of(client.Post("/eval_vln", test::go2_request(test::scene(t), t == 0))));

  // The same episode on a driver of its own, fed what the server decodes.
  auto& models = test::reference_models();
  auto driver = Driver::create(*models.vision, *models.llm, test::test_driver_options());
  driver->reset(test::test_server_options().instruction);
  bool stopped = false;
  for (int t = 0; t < 6; ++t) {
    if (stopped) {
      EXPECT_EQ(replies[static_cast<size_t>(t)], std::vector<int>{0}) << "after a STOP";
      continue;
    }
    Observation o;
    const auto parts = test::go2_request(test::scene(t), false);
    o.rgb = serve::decode_streamvln_request(parts[0].content, "{\"reset\": false}", 4096).rgb;
    std::vector<int> chunk;
    const auto first = driver->step(o);
    ASSERT_TRUE(first.generated);
    for (Action a : first.chunk) chunk.push_back(static_cast<int>(a));
    stopped = first.action == Action::Stop;
    for (size_t i = 1; i < first.chunk.size() && !stopped; ++i)
      stopped = driver->step(o).action == Action::Stop;
    EXPECT_EQ(replies[static_cast<size_t>(t)], chunk) << "request " << t;
  }

  // reset: true starts over: the same frames give the same replies.
  for (int t = 0; t < 3; ++t)
    EXPECT_EQ(actions_of(client.Post("/eval_vln", test::go2_request(test::scene(t), t == 0))),
              replies[static_cast<size_t>(t)])
        << "request " << t << " after reset";
}

// Unconstrained greedy decoding on random weights names no action: StreamVLN then STOPs,
// and every later request gets [0] without running the model, until a reset.
TEST(StreamVlnRoute, AfterStopEveryRequestGetsStopUntilReset) {
  auto driver = test::test_driver_options();
  driver.constrain_to_actions = false;
  driver.max_new_tokens = 4;
  test::TestServer server(test::test_server_options(), driver);
  auto client = server.client();
  EXPECT_EQ(actions_of(client.Post("/eval_vln", test::go2_request(test::scene(0), true))),
            std::vector<int>{0});
  const auto steps_line = [&] {
    const std::string page = client.Get("/metrics")->body;
    const size_t at = page.find("\nedgevln_steps_total ");
    return page.substr(at, page.find('\n', at + 1) - at);
  };
  const std::string before = steps_line();
  for (int t = 1; t < 4; ++t)
    EXPECT_EQ(actions_of(client.Post("/eval_vln", test::go2_request(test::scene(t), false))),
              std::vector<int>{0});
  EXPECT_EQ(steps_line(), before) << "a terminated episode must not step";
  EXPECT_EQ(actions_of(client.Post("/eval_vln", test::go2_request(test::scene(0), true))),
            std::vector<int>{0});
  EXPECT_NE(steps_line(), before) << "reset runs the model again";
}

// The Go2 client's JPEG carries B in its R channel; the server swaps them back.
TEST(StreamVlnRoute, WireBgrIsSwappedBackToRgb) {
  Image red{16, 16, {}};
  for (int i = 0; i < 16 * 16; ++i) red.rgb.insert(red.rgb.end(), {230, 20, 10});
  const std::string wire = test::encode_jpeg(test::swap_red_blue(red), 95);
  const Image raw = vision::decode_image(wire, "wire");
  EXPECT_LT(raw.rgb[0], 60) << "the wire JPEG holds BGR";
  const Image seen = serve::decode_streamvln_request(wire, "{\"reset\": true}", 4096).rgb;
  EXPECT_GT(seen.rgb[0], 200);
  EXPECT_LT(seen.rgb[2], 60);
}

TEST(StreamVlnRoute, InstructionInTheRequestStartsAnEpisode) {
  auto options = test::test_server_options();
  options.instruction.clear();
  test::TestServer server(options);
  auto client = server.client();
  auto result = client.Post("/eval_vln", test::go2_request(test::scene(0), true));
  ASSERT_TRUE(result);
  EXPECT_EQ(result->status, 400);
  EXPECT_NE(result->body.find("--instruction"), std::string::npos) << result->body;
  auto parts = test::go2_request(test::scene(0), true);
  parts[1].content = R"({"reset": true, "instruction": "Go to the kitchen."})";
  EXPECT_FALSE(actions_of(client.Post("/eval_vln", parts)).empty());
  parts[1].content = R"({"reset": false, "instruction": "Go to the bedroom."})";
  result = client.Post("/eval_vln", parts);
  ASSERT_TRUE(result);
  EXPECT_EQ(result->status, 409) << result->body;
  EXPECT_NE(result->body.find("reset"), std::string::npos);
}
