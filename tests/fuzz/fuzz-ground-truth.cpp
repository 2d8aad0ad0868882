// A VLN-CE ground-truth file ({split}_gt.json.gz; eval::read_ground_truth), plain or gzip.
#include <cstdint>

#include "eval/episode-io.h"
#include "fuzz-support.h"

using namespace edgevln;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string& path = fuzz::input_file(data, size);
  fuzz::expect_clean([&] { (void)eval::read_ground_truth(path); });
  return 0;
}
