// A bounded soak: many /eval_vln and JSON-API requests (sessions created and deleted along
// the way) must not grow the resident set beyond a fixed bound. EDGEVLN_SOAK_REQUESTS sets
// the count (a short run by default, a long one in the `heavy` build of this file).
#include <cstdio>

#include "serve-support.h"
#include "telemetry/memory-usage.h"

#ifndef EDGEVLN_SOAK_REQUESTS
#define EDGEVLN_SOAK_REQUESTS 300
#endif

using namespace edgevln;
using nlohmann::json;

TEST(Soak, ResidentMemoryStaysBounded) {
  constexpr int kRequests = EDGEVLN_SOAK_REQUESTS;
  constexpr double kBoundMiB = 24;  // growth allowed after the warm-up
  test::TestServer server;
  auto client = server.client();
  // Distinct frames per step, encoded once: the soak measures the server, not the test.
  std::vector<std::string> jpegs, pngs;
  for (int t = 0; t < 16; ++t) {
    jpegs.push_back(test::encode_jpeg(test::swap_red_blue(test::scene(t))));
    pngs.push_back(test::base64(vision::encode_png(test::scene(t + 50))));
  }
  std::string session;
  const auto request = [&](int i) {
    if (i % 2 == 0) {
      httplib::MultipartFormDataItems parts = {
          {"image", jpegs[static_cast<size_t>(i / 2) % jpegs.size()], "rgb_image", "image/jpg"},
          {"json", i % 64 == 0 ? R"({"reset": true})" : R"({"reset": false})", "", ""}};
      return client.Post("/eval_vln", parts)->status;
    }
    if (i % 50 == 1) {  // a fresh session now and then; the old one is deleted
      if (!session.empty()) client.Delete(("/v1/sessions/" + session).c_str());
      const auto created = client.Post("/v1/sessions", R"({"instruction": "Soak the hallway."})",
                                       "application/json");
      session = json::parse(created->body)["session"];
    }
    const json body = {{"rgb", pngs[static_cast<size_t>(i) % pngs.size()]}};
    return client
        .Post(("/v1/sessions/" + session + "/step").c_str(), body.dump(), "application/json")
        ->status;
  };
  const int warmup = std::min(100, kRequests / 3);
  for (int i = 0; i < warmup; ++i) ASSERT_EQ(request(i), 200) << "request " << i;
  const auto before = telemetry::read_process_memory().rss_bytes;
  for (int i = warmup; i < kRequests; ++i) ASSERT_EQ(request(i), 200) << "request " << i;
  const auto after = telemetry::read_process_memory().rss_bytes;
  const double growth_mib = (static_cast<double>(after) - static_cast<double>(before)) / (1 << 20);
  std::printf("soak: %d requests (%d after warm-up), VmRSS %.1f MiB -> %.1f MiB (%+.1f MiB)\n",
              kRequests, kRequests - warmup, static_cast<double>(before) / (1 << 20),
              static_cast<double>(after) / (1 << 20), growth_mib);
#ifdef __SANITIZE_ADDRESS__
  // ASan holds freed blocks in its quarantine (256 MiB by default), so the resident set grows
  // without a leak; there its leak checker is the test.
  std::printf("soak: the %.0f MiB bound is not checked under AddressSanitizer\n", kBoundMiB);
#else
  EXPECT_LT(growth_mib, kBoundMiB);
#endif
}
