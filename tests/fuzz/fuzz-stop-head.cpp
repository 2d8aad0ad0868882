// A stop-head GGUF (stop::read_head_file: keys, configuration limits, tensor shapes, finite
// weights), LATTE and MLP kinds.
#include <cstdint>

#include "fuzz-support.h"
#include "stop/head-file.h"

using namespace edgevln;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  fuzz::quiet_backend_logs();
  const std::string& path = fuzz::input_file(data, size);
  fuzz::expect_clean([&] { (void)stop::read_head_file(path); });
  return 0;
}
