// A server with a stop head: every model call's rank in the /v1 reply, and the head's STOP in
// both routes (/eval_vln then answers [0] until a reset).
#include "serve-support.h"
#include "stop/head-file.h"

using namespace edgevln;
using nlohmann::json;

namespace {

// LATTE with seeded weights whose trigger (threshold 0, margin 0) fires at the third decision.
std::unique_ptr<StopHead> firing_head() {
  stop::HeadConfig c = stop::default_head_config(stop::HeadKind::Latte, 256, 64, 3);
  c.trigger = {0.0f, 0.0f, 3};
  const std::string path = test::scratch_dir("serve-stop-head") + "/latte.gguf";
  stop::write_head_file(path, {c, stop::initial_weights(c, 2)});
  return StopHead::load(path);
}

test::TinyModels& tapped_models() {
  static test::TinyModels models = test::load_tiny_models({3});
  return models;
}

}  // namespace

TEST(StopHeadRoutes, TheHeadsRankAndStopReachTheClient) {
  const auto head = firing_head();
  DriverOptions driver = test::test_driver_options();
  driver.min_chunk_actions = 4;  // every call answers 4 actions: decisions at steps 0, 4, 8
  test::TestServer server(test::test_server_options(), driver, tapped_models(), head.get());
  auto client = server.client();

  const auto created = client.Post(
      "/v1/sessions", json({{"instruction", "Go to the sofa."}}).dump(), "application/json");
  const std::string id = test::body_of(created)["session"];
  int decisions = 0;
  for (int t = 0; t < 9; ++t) {
    const json request = {{"rgb", test::base64(test::encode_jpeg(test::scene(t)))}};
    const auto result =
        client.Post(("/v1/sessions/" + id + "/step").c_str(), request.dump(), "application/json");
    const json reply = test::body_of(result);
    ASSERT_EQ(result->status, 200) << result->body;
    if (!reply["generated"].get<bool>()) {
      EXPECT_TRUE(reply["stop_rank"].is_null());
      continue;
    }
    ++decisions;
    ASSERT_TRUE(reply["stop_rank"].is_number()) << reply.dump();
    EXPECT_EQ(reply["stop_head_fired"].get<bool>(), decisions == 3) << reply.dump();
    if (decisions == 3) {
      EXPECT_EQ(reply["action"], 0);
    }
  }
  EXPECT_EQ(decisions, 3);

  // StreamVLN's route: one request per model call; the third answers the head's STOP.
  std::vector<json> answers;
  for (int t = 0; t < 4; ++t)
    answers.push_back(test::body_of(
        client.Post("/eval_vln", test::go2_request(test::scene(t), t == 0)))["action"]);
  EXPECT_EQ(answers[0].size(), 4u);
  EXPECT_EQ(answers[1].size(), 4u);
  EXPECT_EQ(answers[2], json::array({0}));
  EXPECT_EQ(answers[3], json::array({0}));  // stopped until a reset
  const json again =
      test::body_of(client.Post("/eval_vln", test::go2_request(test::scene(9), true)));
  EXPECT_EQ(again["action"].size(), 4u);
}
