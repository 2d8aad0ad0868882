// `edgevln serve`'s request decoding (serve/request-decoding): the input's first byte picks the
// route (byte % 4, so '0'..'3' in the corpus), the rest is what that route hands the decoder.
//   0  /eval_vln: the multipart form's field 'json', a NUL byte, then the file 'image'
//      (decode_streamvln_request; httplib has split the form by then)
//   1  POST /v1/sessions/{id}/step body (parse_json_object + decode_step_request: base64
//      RGB/depth, pose, intrinsics)
//   2  POST /v1/sessions body (parse_json_object)
//   3  a base64 field alone (decode_base64)
#include <nlohmann/json.hpp>

#include <cstdint>
#include <string>

#include "fuzz-support.h"
#include "serve/request-decoding.h"

using namespace edgevln;

namespace {
// serve's default --max-image-side.
constexpr int kMaxImageSide = 4096;
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const std::string body(reinterpret_cast<const char*>(data) + 1, size - 1);
  switch (data[0] % 4) {
    case 0: {
      const auto parts = fuzz::split_at_nul(body);
      const std::string json_field(parts.first), image(parts.second);
      fuzz::expect_clean(
          [&] { (void)serve::decode_streamvln_request(image, json_field, kMaxImageSide); });
      break;
    }
    case 1:
      fuzz::expect_clean([&] {
        (void)serve::decode_step_request(serve::parse_json_object(body, "step request body"),
                                         kMaxImageSide);
      });
      break;
    case 2:
      fuzz::expect_clean([&] { (void)serve::parse_json_object(body, "POST /v1/sessions body"); });
      break;
    default:
      fuzz::expect_clean([&] { (void)serve::decode_base64(body, "field"); });
      break;
  }
  return 0;
}
