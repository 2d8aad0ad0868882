#include "vision/projector-whitening.h"

#include <edgevln/edgevln.h>

#include <algorithm>
#include <cmath>

#include "gguf.h"
#include "model/backbone-format.h"
#include "model/gguf-file.h"
#include "model/gguf-writer.h"
#include "model/tensor-encode.h"

namespace edgevln::vision {
namespace {

// Eigenvalues and eigenvectors of a symmetric n x n matrix (row-major, destroyed) by cyclic
// Jacobi rotations: values[k] with eigenvector column k of `vectors`.
void symmetric_eigen(std::vector<double>& a, size_t n, std::vector<double>* values,
                     std::vector<double>* vectors) {
  std::vector<double>& v = *vectors;
  v.assign(n * n, 0.0);
  for (size_t i = 0; i < n; ++i) v[i * n + i] = 1.0;
  double total = 0;
  for (const double x : a) total += x * x;
  for (int sweep = 0; sweep < 100; ++sweep) {
    double off = 0;
    for (size_t p = 0; p < n; ++p)
      for (size_t q = p + 1; q < n; ++q) off += a[p * n + q] * a[p * n + q];
    if (off <= 1e-30 * total) break;
    for (size_t p = 0; p < n; ++p)
      for (size_t q = p + 1; q < n; ++q) {
        const double apq = a[p * n + q];
        if (std::abs(apq) < 1e-300) continue;
        const double theta = (a[q * n + q] - a[p * n + p]) / (2 * apq);
        const double t =
            (theta >= 0 ? 1.0 : -1.0) / (std::abs(theta) + std::sqrt(theta * theta + 1));
        const double c = 1 / std::sqrt(t * t + 1), s = t * c;
        for (size_t k = 0; k < n; ++k) {  // columns p, q
          const double akp = a[k * n + p], akq = a[k * n + q];
          a[k * n + p] = c * akp - s * akq;
          a[k * n + q] = s * akp + c * akq;
        }
        for (size_t k = 0; k < n; ++k) {  // rows p, q
          const double apk = a[p * n + k], aqk = a[q * n + k];
          a[p * n + k] = c * apk - s * aqk;
          a[q * n + k] = s * apk + c * aqk;
        }
        for (size_t k = 0; k < n; ++k) {
          const double vkp = v[k * n + p], vkq = v[k * n + q];
          v[k * n + p] = c * vkp - s * vkq;
          v[k * n + q] = s * vkp + c * vkq;
        }
      }
  }
  values->resize(n);
  for (size_t i = 0; i < n; ++i) (*values)[i] = a[i * n + i];
}

}  // namespace

ProjectorWhitening fit_projector_whitening(const std::vector<float>& rows, int dim,
                                           double target_rms, double min_relative_variance) {
  if (dim < 1 || rows.size() % static_cast<size_t>(dim) != 0)
    throw Error("projector whitening: " + std::to_string(rows.size()) +
                " values are not whole rows of " + std::to_string(dim));
  const size_t n = static_cast<size_t>(dim), count = rows.size() / n;
  if (count < 2) throw Error("projector whitening: needs at least two token rows");
  if (!(target_rms > 0)) throw Error("projector whitening: the target RMS must be > 0");
  if (!(min_relative_variance >= 0 && min_relative_variance < 1))
    throw Error("projector whitening: the relative variance threshold must be in [0, 1)");

  std::vector<double> mean(n, 0.0), covariance(n * n, 0.0), centred(n);
  for (size_t r = 0; r < count; ++r)
    for (size_t i = 0; i < n; ++i) mean[i] += rows[r * n + i];
  for (auto& m : mean) m /= double(count);
  for (size_t r = 0; r < count; ++r) {
    for (size_t i = 0; i < n; ++i) centred[i] = rows[r * n + i] - mean[i];
    for (size_t i = 0; i < n; ++i)
      for (size_t j = 0; j <= i; ++j) covariance[i * n + j] += centred[i] * centred[j];
  }
  for (size_t i = 0; i < n; ++i)
    for (size_t j = 0; j <= i; ++j)
      covariance[j * n + i] = covariance[i * n + j] /= double(count - 1);

  std::vector<double> values, vectors;
  symmetric_eigen(covariance, n, &values, &vectors);
  const double largest = *std::max_element(values.begin(), values.end());
  if (!(largest > 0)) throw Error("projector whitening: the token rows do not vary");
  std::vector<size_t> kept;
  for (size_t k = 0; k < n; ++k)
    if (values[k] > min_relative_variance * largest) kept.push_back(k);

  ProjectorWhitening w;
  w.dim = dim;
  w.directions = static_cast<int>(kept.size());
  // s^2 x directions = dim x target_rms^2: the whitened rows' mean square per coordinate.
  w.scale = target_rms * std::sqrt(double(n) / double(kept.size()));
  w.matrix.assign(n * n, 0.0);
  for (const size_t k : kept) {
    const double g = w.scale / std::sqrt(values[k]);
    for (size_t i = 0; i < n; ++i)
      for (size_t j = 0; j < n; ++j)
        w.matrix[i * n + j] += g * vectors[i * n + k] * vectors[j * n + k];
  }
  w.offset.assign(n, 0.0);
  for (size_t i = 0; i < n; ++i)
    for (size_t j = 0; j < n; ++j) w.offset[i] -= w.matrix[i * n + j] * mean[j];
  return w;
}

std::vector<float> apply_projector_whitening(const ProjectorWhitening& w,
                                             const std::vector<float>& rows) {
  const size_t n = static_cast<size_t>(w.dim);
  if (n == 0 || rows.size() % n != 0)
    throw Error("projector whitening: rows do not have the whitening's size " +
                std::to_string(w.dim));
  std::vector<float> out(rows.size());
  for (size_t r = 0; r < rows.size() / n; ++r)
    for (size_t i = 0; i < n; ++i) {
      double x = w.offset[i];
      for (size_t j = 0; j < n; ++j) x += w.matrix[i * n + j] * rows[r * n + j];
      out[r * n + i] = static_cast<float>(x);
    }
  return out;
}

void write_whitened_vision(const std::string& in_path, const ProjectorWhitening& w,
                           const std::string& out_path, const std::string& description) {
  const model::GgufFile in(in_path);
  const model::VisionConfig config = model::read_vision_config(in);
  const int64_t hidden = config.projector_hidden, d = config.projection_dim;
  if (w.dim != d)
    throw Error(in_path + ": projection size " + std::to_string(d) + ", but the whitening is " +
                std::to_string(w.dim));
  const model::TensorInfo& weight_info = in.require_tensor("mm.2.weight", {hidden, d});
  const model::TensorInfo& bias_info = in.require_tensor("mm.2.bias", {d});
  auto read_f32 = [&](const model::TensorInfo& t, int64_t nrows, int64_t per_row) {
    std::vector<uint8_t> raw(t.bytes);
    in.read_tensor_data(t, raw.data());
    return model::decode_rows(t.type, raw.data(), nrows, per_row);
  };
  const std::vector<float> weight = read_f32(weight_info, d, hidden);
  const std::vector<float> bias = read_f32(bias_info, 1, d);
  // x' = A (W h + b) + c: weight A W, bias A b + c.
  const size_t n = static_cast<size_t>(d), m = static_cast<size_t>(hidden);
  std::vector<float> new_weight(n * m), new_bias(n);
  for (size_t i = 0; i < n; ++i) {
    double b = w.offset[i];
    for (size_t k = 0; k < n; ++k) b += w.matrix[i * n + k] * bias[k];
    new_bias[i] = static_cast<float>(b);
    for (size_t j = 0; j < m; ++j) {
      double x = 0;
      for (size_t k = 0; k < n; ++k) x += w.matrix[i * n + k] * weight[k * m + j];
      new_weight[i * m + j] = static_cast<float>(x);
    }
  }

  model::GgufWriter writer(out_path);
  gguf_set_kv(writer.meta(), in.raw());
  gguf_remove_key(writer.meta(), "edgevln.synth.recipe");  // no longer the synth's file
  writer.set_string("edgevln.vision.whitening", description);
  auto written_type = [](const model::TensorInfo& t) {
    return t.name == "mm.2.weight" || t.name == "mm.2.bias" ? GGML_TYPE_F32 : t.type;
  };
  for (const model::TensorInfo& t : in.tensors())
    writer.declare_tensor(t.name, written_type(t), t.shape);
  writer.write_header();
  std::vector<uint8_t> raw;
  for (const model::TensorInfo& t : in.tensors()) {
    if (t.name == "mm.2.weight") {
      const auto bytes = model::encode_rows(GGML_TYPE_F32, new_weight.data(), d, hidden);
      writer.write_tensor(t.name, bytes.data(), bytes.size());
    } else if (t.name == "mm.2.bias") {
      const auto bytes = model::encode_rows(GGML_TYPE_F32, new_bias.data(), 1, d);
      writer.write_tensor(t.name, bytes.data(), bytes.size());
    } else {
      raw.resize(t.bytes);
      in.read_tensor_data(t, raw.data());
      writer.write_tensor(t.name, raw.data(), raw.size());
    }
  }
  writer.finish();
}

}  // namespace edgevln::vision
