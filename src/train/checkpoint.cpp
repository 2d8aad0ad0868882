#include "train/checkpoint.h"

#include <edgevln/edgevln.h>

#include <cstring>
#include <set>

#include "common/strings.h"
#include "gguf.h"
#include "model/gguf-file.h"
#include "model/gguf-writer.h"

namespace edgevln::train {

namespace {

constexpr const char* kKind = "edgevln.checkpoint.kind";
constexpr const char* kSeed = "edgevln.checkpoint.seed";
constexpr const char* kStep = "edgevln.checkpoint.step";
constexpr const char* kEpoch = "edgevln.checkpoint.epoch";
constexpr const char* kPosition = "edgevln.checkpoint.epoch_position";
constexpr const char* kEpochSize = "edgevln.checkpoint.epoch_size";
constexpr const char* kLossSum = "edgevln.checkpoint.epoch_loss_sum";
constexpr const char* kLabels = "edgevln.checkpoint.epoch_labels";
constexpr const char* kCorrect = "edgevln.checkpoint.epoch_correct";
constexpr const char* kExtra = "edgevln.checkpoint.extra.";

int64_t find_key(const model::GgufFile& file, const char* key, gguf_type type,
                 const char* type_name) {
  const int64_t id = gguf_find_key(file.raw(), key);
  if (id < 0) throw Error(file.path() + ": missing key '" + key + "' (a trainer checkpoint)");
  if (gguf_get_kv_type(file.raw(), id) != type)
    throw Error(file.path() + ": key '" + key + "' is not " + type_name);
  return id;
}

uint64_t get_u64(const model::GgufFile& file, const char* key) {
  return gguf_get_val_u64(file.raw(), find_key(file, key, GGUF_TYPE_UINT64, "a u64"));
}

int64_t get_i64(const model::GgufFile& file, const char* key) {
  return gguf_get_val_i64(file.raw(), find_key(file, key, GGUF_TYPE_INT64, "an i64"));
}

}  // namespace

void save_checkpoint(const std::string& path, const AdamW& optimizer, const TrainingCounters& c,
                     const std::string& kind, const CheckpointExtras& extras) {
  model::GgufWriter writer(path);
  gguf_context* meta = writer.meta();
  writer.set_string(kKind, kind);
  for (const auto& [name, value] : extras) gguf_set_val_f64(meta, (kExtra + name).c_str(), value);
  gguf_set_val_u64(meta, kSeed, c.seed);
  gguf_set_val_i64(meta, kStep, c.step);
  gguf_set_val_i64(meta, kEpoch, c.epoch);
  gguf_set_val_i64(meta, kPosition, c.epoch_position);
  gguf_set_val_i64(meta, kEpochSize, c.epoch_size);
  gguf_set_val_f64(meta, kLossSum, c.epoch_loss_sum);
  gguf_set_val_i64(meta, kLabels, c.epoch_labels);
  gguf_set_val_i64(meta, kCorrect, c.epoch_correct);
  for (const auto& p : optimizer.parameters()) {
    const std::vector<int64_t> shape(p.weight->ne, p.weight->ne + ggml_n_dims(p.weight));
    const std::string name = p.weight->name;
    for (const char* suffix : {"", ".adam_m", ".adam_v"})
      writer.declare_tensor(name + suffix, GGML_TYPE_F32, shape);
  }
  writer.write_header();
  for (const auto& p : optimizer.parameters()) {
    const std::string name = p.weight->name;
    const size_t bytes = p.m.size() * sizeof(float);
    writer.write_tensor(name, p.weight->data, bytes);
    writer.write_tensor(name + ".adam_m", p.m.data(), bytes);
    writer.write_tensor(name + ".adam_v", p.v.data(), bytes);
  }
  writer.finish();
}

TrainingCounters load_checkpoint(const std::string& path, AdamW& optimizer, const std::string& kind,
                                 CheckpointExtras* extras) {
  if (optimizer.has_gradient())
    throw Error(path + ": cannot load a checkpoint with gradients pending");
  model::GgufFile file(path);
  if (file.get_string_or(kKind, "") != kind)
    throw Error(path + ": key '" + kKind + "' is '" + file.get_string_or(kKind, "(none)") +
                "', expected '" + kind + "' (a checkpoint of another trainer)");
  TrainingCounters c;
  c.seed = get_u64(file, kSeed);
  c.step = get_i64(file, kStep);
  c.epoch = get_i64(file, kEpoch);
  c.epoch_position = get_i64(file, kPosition);
  c.epoch_size = get_i64(file, kEpochSize);
  c.epoch_loss_sum =
      gguf_get_val_f64(file.raw(), find_key(file, kLossSum, GGUF_TYPE_FLOAT64, "an f64"));
  c.epoch_labels = get_i64(file, kLabels);
  c.epoch_correct = get_i64(file, kCorrect);
  CheckpointExtras read_extras;
  if (extras)
    for (const auto& [name, value] : *extras) {
      const std::string key = kExtra + name;
      read_extras[name] =
          gguf_get_val_f64(file.raw(), find_key(file, key.c_str(), GGUF_TYPE_FLOAT64, "an f64"));
    }
  // Check every tensor before changing anything: a bad file leaves the trainer as it was. A
  // checkpoint that trains more than this optimizer (another setting of what trains) is refused,
  // as is one that trains less (a tensor missing).
  std::set<std::string> trained;
  for (const auto& p : optimizer.parameters()) trained.insert(p.weight->name);
  for (const model::TensorInfo& t : file.tensors()) {
    const bool moment = ends_with(t.name, ".adam_m") || ends_with(t.name, ".adam_v");
    if (!moment && !trained.count(t.name))
      throw Error(path + ": checkpoint of a run that trains '" + t.name +
                  "', which this trainer does not train (another setting of what trains)");
  }
  std::vector<const model::TensorInfo*> infos;
  for (const auto& p : optimizer.parameters()) {
    const std::vector<int64_t> shape(p.weight->ne, p.weight->ne + ggml_n_dims(p.weight));
    const std::string name = p.weight->name;
    for (const char* suffix : {"", ".adam_m", ".adam_v"})
      infos.push_back(&file.require_tensor(name + suffix, shape, {GGML_TYPE_F32}));
  }
  size_t i = 0;
  for (auto& p : optimizer.parameters()) {
    file.read_tensor_data(*infos[i++], p.weight->data);
    file.read_tensor_data(*infos[i++], p.m.data());
    file.read_tensor_data(*infos[i++], p.v.data());
    p.recompute_active();
  }
  optimizer.set_steps(c.step);
  if (extras) *extras = read_extras;
  return c;
}

}  // namespace edgevln::train
