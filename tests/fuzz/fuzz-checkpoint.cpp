// A trainer checkpoint GGUF (train::load_checkpoint: kind, counters, extras, every weight's
// and AdamW moment's name, shape and type) into a two-tensor optimizer. Corpus: checkpoints
// saved from that optimizer, truncated and edited ones.
#include <cstdint>
#include <memory>
#include <vector>

#include "fuzz-support.h"
#include "ggml.h"
#include "train/adamw.h"
#include "train/checkpoint.h"

using namespace edgevln;

namespace {

// The parameters the corpus's checkpoints were saved from (make-seeds.cpp writes the same).
struct Parameters {
  ggml_context* ctx = nullptr;
  std::unique_ptr<train::AdamW> optimizer;

  Parameters() {
    ggml_init_params params = {/*mem_size=*/1 << 16, /*mem_buffer=*/nullptr, /*no_alloc=*/false};
    ctx = ggml_init(params);
    ggml_tensor* weight = ggml_new_tensor_2d(ctx, GGML_TYPE_F32, 3, 2);
    ggml_set_name(weight, "w.weight");
    ggml_tensor* bias = ggml_new_tensor_1d(ctx, GGML_TYPE_F32, 3);
    ggml_set_name(bias, "b.bias");
    optimizer = std::make_unique<train::AdamW>(std::vector<ggml_tensor*>{weight, bias},
                                               train::AdamWOptions{});
  }
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  fuzz::quiet_backend_logs();
  static Parameters parameters;
  const std::string& path = fuzz::input_file(data, size);
  fuzz::expect_clean([&] {
    train::CheckpointExtras extras = {{"best_val", 0.0}};
    (void)train::load_checkpoint(path, *parameters.optimizer, train::kBackboneCheckpoint, &extras);
  });
  return 0;
}
