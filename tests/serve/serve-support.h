// The real server on the tiny synthetic backbone, in this process, over loopback; and the
// request pieces StreamVLN's Go2 client and the JSON API send.
#pragma once

#include <edgevln/edgevln.h>
#include <gtest/gtest.h>
#include <httplib.h>

#include <nlohmann/json.hpp>

#include <thread>

#include "serve/http-server.h"
#include "stb_image_write.h"
#include "test-support.h"
#include "vision/image-io.h"

namespace edgevln::test {

struct TinyModels {
  std::unique_ptr<VisionEncoder> vision;
  std::unique_ptr<LanguageModel> llm;
};

inline TinyModels load_tiny_models(const std::vector<int>& tap_layers = {}) {
  const auto files = tiny_backbone();
  LanguageModel::Options options;
  options.context = 4096;
  options.sequences = 2;  // for the pipelined strategy; the others use sequence 0 alone
  options.tap_layers = tap_layers;
  return TinyModels{VisionEncoder::load(files.vision_path),
                    LanguageModel::load(files.llm_path, options)};
}

// The servers' pair, one per test binary: loading is the slow part.
inline TinyModels& tiny_models() {
  static TinyModels models = load_tiny_models();
  return models;
}

// A second pair for reference drivers, so they never touch the server's KV cache.
inline TinyModels& reference_models() {
  static TinyModels models = load_tiny_models();
  return models;
}

// Varied actions from random weights, windows short enough to cross in a test.
inline DriverOptions test_driver_options() {
  DriverOptions options;
  options.constrain_to_actions = true;
  options.max_chunk_actions = 4;
  options.window_steps = 8;
  options.memory_frames = 4;
  return options;
}

inline serve::ServerOptions test_server_options() {
  serve::ServerOptions options;
  options.port = 0;
  options.instruction = "Walk forward and immediately stop when you exit the room.";
  options.read_timeout_s = 1;
  options.write_timeout_s = 1;
  return options;
}

// A server running on its own thread for the lifetime of the object, on the shared tiny pair
// unless given other models (and a stop head).
class TestServer {
 public:
  explicit TestServer(const serve::ServerOptions& options = test_server_options(),
                      const DriverOptions& driver = test_driver_options(),
                      TinyModels& models = tiny_models(), const StopHead* stop_head = nullptr)
      : server_(*models.vision, *models.llm, driver, options, stop_head),
        port_(server_.bind()),
        thread_([this] { server_.run(); }) {}
  ~TestServer() {
    server_.stop();
    thread_.join();
  }
  int port() const { return port_; }
  httplib::Client client() const {
    httplib::Client c("127.0.0.1", port_);
    c.set_read_timeout(60, 0);
    return c;
  }

 private:
  serve::Server server_;
  int port_;
  std::thread thread_;
};

// A scene in true RGB that changes with t.
inline Image scene(int t, int w = 64, int h = 48) {
  Image image{w, h, std::vector<uint8_t>(static_cast<size_t>(w) * h * 3)};
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      uint8_t* p = &image.rgb[(static_cast<size_t>(y) * w + x) * 3];
      p[0] = static_cast<uint8_t>((x * 4 + t * 23) % 256);
      p[1] = static_cast<uint8_t>((y * 5 + t * 7) % 256);
      p[2] = static_cast<uint8_t>(((x / 8 + y / 8 + t) % 2) * 220);
    }
  return image;
}

inline std::string encode_jpeg(const Image& image, int quality = 75) {
  std::string out;
  stbi_write_jpg_to_func(
      [](void* context, void* data, int size) {
        static_cast<std::string*>(context)->append(static_cast<const char*>(data),
                                                   static_cast<size_t>(size));
      },
      &out, image.width, image.height, 3, image.rgb.data(), quality);
  return out;
}

inline Image swap_red_blue(Image image) {
  for (size_t i = 0; i + 2 < image.rgb.size(); i += 3) std::swap(image.rgb[i], image.rgb[i + 2]);
  return image;
}

// What StreamVLN's Go2 client uploads for a camera frame: cv_bridge gives BGR, Pillow takes
// the array as RGB and saves a JPEG (quality 75); files = {'image': ('rgb_image', bytes,
// 'image/jpg')}, data = {'json': json.dumps({'reset': ...})}.
inline httplib::MultipartFormDataItems go2_request(const Image& true_rgb, bool reset) {
  return {{"image", encode_jpeg(swap_red_blue(true_rgb)), "rgb_image", "image/jpg"},
          {"json", reset ? "{\"reset\": true}" : "{\"reset\": false}", "", ""}};
}

inline std::string base64(const std::string& bytes) {
  static const char* alphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const uint32_t v = static_cast<uint32_t>(static_cast<uint8_t>(bytes[i])) << 16 |
                       static_cast<uint32_t>(static_cast<uint8_t>(bytes[i + 1])) << 8 |
                       static_cast<uint8_t>(bytes[i + 2]);
    for (int s = 18; s >= 0; s -= 6) out.push_back(alphabet[(v >> s) & 63]);
  }
  if (i < bytes.size()) {
    uint32_t v = static_cast<uint32_t>(static_cast<uint8_t>(bytes[i])) << 16;
    if (i + 1 < bytes.size()) v |= static_cast<uint32_t>(static_cast<uint8_t>(bytes[i + 1])) << 8;
    out.push_back(alphabet[(v >> 18) & 63]);
    out.push_back(alphabet[(v >> 12) & 63]);
    out.push_back(i + 1 < bytes.size() ? alphabet[(v >> 6) & 63] : '=');
    out.push_back('=');
  }
  return out;
}

inline nlohmann::json body_of(const httplib::Result& result) {
  EXPECT_TRUE(result) << "no response: " << httplib::to_string(result.error());
  if (!result) return {};
  return nlohmann::json::parse(result->body, nullptr, false);
}

}  // namespace edgevln::test
