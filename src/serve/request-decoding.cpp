#include "serve/request-decoding.h"

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstring>

#include "serve/http-error.h"
#include "vision/image-io.h"

namespace edgevln::serve {

namespace {

using nlohmann::json;

int base64_value(char c) {
  if (c >= 'A' && c <= 'Z') return c - 'A';
  if (c >= 'a' && c <= 'z') return c - 'a' + 26;
  if (c >= '0' && c <= '9') return c - '0' + 52;
  if (c == '+') return 62;
  if (c == '/') return 63;
  return -1;
}

// Decoding errors from image-io name the field already; they become 400s here.
template <class F>
auto as_bad_request(F&& decode) {
  try {
    return decode();
  } catch (const HttpError&) {
    throw;
  } catch (const Error& e) {
    throw bad_request(e.what());
  }
}

const json& member(const json& object, const char* key, const std::string& where) {
  const auto it = object.find(key);
  if (it == object.end()) throw bad_request(where + ": missing field '" + key + "'");
  return *it;
}

std::string string_field(const json& object, const char* key, const std::string& where) {
  const json& value = member(object, key, where);
  if (!value.is_string())
    throw bad_request(where + "." + key + ": expected a string, got " + value.type_name());
  return value.get<std::string>();
}

float number_at(const json& value, const std::string& where) {
  if (!value.is_number())
    throw bad_request(where + ": expected a number, got " + value.type_name());
  const double number = value.get<double>();
  if (!std::isfinite(number)) throw bad_request(where + ": expected a finite number");
  return static_cast<float>(number);
}

std::vector<float> numbers(const json& object, const char* key, size_t count,
                           const std::string& where) {
  const json& value = member(object, key, where);
  const std::string field = where + "." + key;
  if (!value.is_array() || value.size() != count)
    throw bad_request(field + ": expected an array of " + std::to_string(count) + " numbers");
  std::vector<float> out;
  for (size_t i = 0; i < count; ++i)
    out.push_back(number_at(value[i], field + "[" + std::to_string(i) + "]"));
  return out;
}

int positive_int(const json& object, const char* key, int max, const std::string& where) {
  const json& value = member(object, key, where);
  if (!value.is_number_integer() || value.get<int64_t>() <= 0 || value.get<int64_t>() > max)
    throw bad_request(where + "." + key + ": expected an integer in 1.." + std::to_string(max));
  return static_cast<int>(value.get<int64_t>());
}

DepthImage decode_depth(const json& depth, int max_side) {
  const std::string where = "depth";
  if (!depth.is_object()) throw bad_request("depth: expected an object");
  const std::string format = string_field(depth, "format", where);
  const std::string bytes = decode_base64(string_field(depth, "data", where), "depth.data");
  if (format == "png16_mm")
    return as_bad_request(
        [&] { return vision::decode_depth_png_mm(bytes, "depth.data", max_side); });
  if (format != "f32_m")
    throw bad_request("depth.format: expected 'png16_mm' or 'f32_m', got '" + format + "'");
  DepthImage out;
  out.width = positive_int(depth, "width", max_side, where);
  out.height = positive_int(depth, "height", max_side, where);
  const size_t pixels = static_cast<size_t>(out.width) * static_cast<size_t>(out.height);
  if (bytes.size() != pixels * sizeof(float))
    throw bad_request("depth.data: " + std::to_string(bytes.size()) + " bytes, expected " +
                      std::to_string(pixels * sizeof(float)) +
                      " (width*height float32, little-endian)");
  out.metres.resize(pixels);
  std::memcpy(out.metres.data(), bytes.data(), bytes.size());  // the server runs little-endian
  return out;
}

Pose decode_pose(const json& pose) {
  if (!pose.is_object()) throw bad_request("pose: expected an object");
  Pose out;
  if (pose.contains("camera_to_world")) {
    const auto m = numbers(pose, "camera_to_world", 16, "pose");
    std::copy(m.begin(), m.end(), out.m);
    if (m[12] != 0 || m[13] != 0 || m[14] != 0 || m[15] != 1)
      throw bad_request("pose.camera_to_world: the last row must be [0, 0, 0, 1]");
    return out;
  }
  if (!pose.contains("position"))
    throw bad_request("pose: expected 'camera_to_world' (16 numbers) or 'position' + 'quaternion'");
  const auto p = numbers(pose, "position", 3, "pose");
  auto q = numbers(pose, "quaternion", 4, "pose");  // x, y, z, w
  const double norm = std::sqrt(double{q[0]} * q[0] + double{q[1]} * q[1] + double{q[2]} * q[2] +
                                double{q[3]} * q[3]);
  if (norm < 1e-6)
    throw bad_request("pose.quaternion: expected a non-zero quaternion [x, y, z, w]");
  const double x = q[0] / norm, y = q[1] / norm, z = q[2] / norm, w = q[3] / norm;
  const double r[9] = {1 - 2 * (y * y + z * z), 2 * (x * y - z * w),     2 * (x * z + y * w),
                       2 * (x * y + z * w),     1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
                       2 * (x * z - y * w),     2 * (y * z + x * w),     1 - 2 * (x * x + y * y)};
  for (int row = 0; row < 3; ++row) {
    for (int col = 0; col < 3; ++col) out.m[row * 4 + col] = static_cast<float>(r[row * 3 + col]);
    out.m[row * 4 + 3] = p[static_cast<size_t>(row)];
  }
  return out;
}

Intrinsics decode_intrinsics(const json& k) {
  if (!k.is_object()) throw bad_request("intrinsics: expected an object {fx, fy, cx, cy}");
  Intrinsics out;
  out.fx = number_at(member(k, "fx", "intrinsics"), "intrinsics.fx");
  out.fy = number_at(member(k, "fy", "intrinsics"), "intrinsics.fy");
  out.cx = number_at(member(k, "cx", "intrinsics"), "intrinsics.cx");
  out.cy = number_at(member(k, "cy", "intrinsics"), "intrinsics.cy");
  if (out.fx <= 0 || out.fy <= 0)
    throw bad_request("intrinsics: fx and fy must be positive (pixels of the depth image)");
  return out;
}

}  // namespace

std::string decode_base64(const std::string& text, const std::string& what) {
  std::string out;
  out.reserve(text.size() / 4 * 3 + 3);
  uint32_t bits = 0;
  int count = 0;
  size_t end = text.size();
  while (end > 0 && text[end - 1] == '=') --end;
  if (text.size() - end > 2) throw bad_request(what + ": not base64 (too much '=' padding)");
  for (size_t i = 0; i < end; ++i) {
    const int value = base64_value(text[i]);
    if (value < 0)
      throw bad_request(what + ": not base64 (character " + std::to_string(i) +
                        " is outside A-Z a-z 0-9 + /)");
    bits = (bits << 6) | static_cast<uint32_t>(value);
    if (++count == 4) {
      out.push_back(static_cast<char>((bits >> 16) & 0xFF));
      out.push_back(static_cast<char>((bits >> 8) & 0xFF));
      out.push_back(static_cast<char>(bits & 0xFF));
      bits = 0;
      count = 0;
    }
  }
  if (count == 1) throw bad_request(what + ": not base64 (truncated)");
  if (count == 2) out.push_back(static_cast<char>((bits >> 4) & 0xFF));
  if (count == 3) {
    out.push_back(static_cast<char>((bits >> 10) & 0xFF));
    out.push_back(static_cast<char>((bits >> 2) & 0xFF));
  }
  return out;
}

json parse_json_object(const std::string& body, const std::string& what) {
  json value = json::parse(body, nullptr, false);
  if (value.is_discarded()) throw bad_request(what + ": not valid JSON");
  if (!value.is_object()) throw bad_request(what + ": expected a JSON object");
  return value;
}

StreamVlnRequest decode_streamvln_request(const std::string& image, const std::string& json_field,
                                          int max_image_side) {
  const json data = parse_json_object(json_field, "form field 'json'");
  StreamVlnRequest request;
  const json& reset = member(data, "reset", "form field 'json'");
  if (!reset.is_boolean())
    throw bad_request("form field 'json': 'reset' must be true or false, got " +
                      std::string(reset.type_name()));
  request.reset = reset.get<bool>();
  if (data.contains("instruction")) {
    request.instruction = string_field(data, "instruction", "form field 'json'");
    if (request.instruction->empty())
      throw bad_request("form field 'json': 'instruction' must not be empty");
  }
  request.rgb =
      as_bad_request([&] { return vision::decode_image(image, "file 'image'", max_image_side); });
  for (size_t i = 0; i + 2 < request.rgb.rgb.size(); i += 3)
    std::swap(request.rgb.rgb[i], request.rgb.rgb[i + 2]);
  return request;
}

Observation decode_step_request(const json& body, int max_image_side) {
  Observation observation;
  const std::string rgb = decode_base64(string_field(body, "rgb", "step request"), "rgb");
  observation.rgb =
      as_bad_request([&] { return vision::decode_image(rgb, "rgb", max_image_side); });
  if (body.contains("depth") && !body["depth"].is_null()) {
    observation.depth = decode_depth(body["depth"], max_image_side);
    observation.has_depth = true;
  }
  if (body.contains("pose") && !body["pose"].is_null()) {
    observation.camera_to_world = decode_pose(body["pose"]);
    observation.has_pose = true;
  }
  if (body.contains("intrinsics") && !body["intrinsics"].is_null())
    observation.intrinsics = decode_intrinsics(body["intrinsics"]);
  return observation;
}

}  // namespace edgevln::serve
