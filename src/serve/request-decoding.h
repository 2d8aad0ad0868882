// Turning request bodies into driver observations: StreamVLN's multipart form (/eval_vln) and
// EdgeVLN's JSON step request (/v1/sessions/{id}/step). Every problem throws HttpError 400
// naming the field and what was expected (docs/serving.md).
#pragma once

#include <edgevln/edgevln.h>

#include <nlohmann/json_fwd.hpp>

#include <optional>
#include <string>

namespace edgevln::serve {

// RFC 4648 base64 (standard alphabet, padding optional); `what` names the field in errors.
std::string decode_base64(const std::string& text, const std::string& what);

// What one /eval_vln request carries.
struct StreamVlnRequest {
  Image rgb;  // true RGB: the wire's R and B are already swapped back
  bool reset = false;
  std::optional<std::string> instruction;
};

// `image` is the uploaded file's bytes, `json_field` the form field `json`. StreamVLN's Go2
// client JPEG-encodes a BGR array as if it were RGB and its server swaps R and B after
// decoding (docs/upstream-facts.md, "9. Real-robot server and Go2 client"); this does the
// same swap.
StreamVlnRequest decode_streamvln_request(const std::string& image, const std::string& json_field,
                                          int max_image_side);

// {"rgb": base64 JPEG/PNG, "depth": {...}, "pose": {...}, "intrinsics": {...}}.
Observation decode_step_request(const nlohmann::json& body, int max_image_side);

// Parses a request body as a JSON object; 400 when it is not one.
nlohmann::json parse_json_object(const std::string& body, const std::string& what);

}  // namespace edgevln::serve
