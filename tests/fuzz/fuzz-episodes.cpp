// A VLN-CE episodes file (eval::read_episodes), plain JSON or gzip as R2R-CE ships it.
#include <cstdint>

#include "eval/episode-io.h"
#include "fuzz-support.h"

using namespace edgevln;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string& path = fuzz::input_file(data, size);
  fuzz::expect_clean([&] { (void)eval::read_episodes(path); });
  return 0;
}
