// A stop-head feature collection directory (stop::Collection: collection.json,
// episodes.jsonl, the memory-mapped features.f32), then every row the trainer would read and
// every episode's labels. The input is collection.json, a NUL byte, episodes.jsonl, a NUL
// byte, then the features file's bytes (which may hold NULs themselves).
#include <cstdint>
#include <string>

#include "fuzz-support.h"
#include "stop/collection-file.h"

using namespace edgevln;

namespace {

// The first and last float of every row the episodes index, where a trainer reads them.
float touch_rows(const stop::Collection& collection) {
  float sum = 0;
  const auto& meta = collection.meta();
  for (size_t i = 0; i < collection.episodes().size(); ++i) {
    const float* instruction = collection.instruction(i);
    sum += instruction[0] + instruction[meta.llm_width - 1];
    for (size_t k = 0; k < collection.episodes()[i].decisions(); ++k) {
      const float* row = collection.decision(i, k);
      sum += row[0] + row[meta.decision_width() - 1];
    }
    for (float target : stop::episode_targets(collection.episodes()[i])) sum += target;
  }
  for (int layer : meta.tap_layers) sum += static_cast<float>(collection.hidden_offset(layer));
  return sum + static_cast<float>(collection.vision_offset());
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string& dir = fuzz::input_dir();
  const auto first = fuzz::split_at_nul(fuzz::as_view(data, size));
  const auto second = fuzz::split_at_nul(first.second);
  const std::string paths[3] = {dir + "/collection.json", dir + "/episodes.jsonl",
                                dir + "/features.f32"};
  const std::string_view parts[3] = {first.first, second.first, second.second};
  for (int k = 0; k < 3; ++k) {
    fuzz::remove_file(paths[k]);
    if (!parts[k].empty()) fuzz::write_file(paths[k], parts[k]);
  }
  fuzz::expect_clean([&] {
    const stop::Collection collection({dir});
    volatile float sink = touch_rows(collection);
    (void)sink;
  });
  return 0;
}
