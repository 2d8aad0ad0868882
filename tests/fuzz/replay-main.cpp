// The main of a fuzz target outside libFuzzer builds: runs LLVMFuzzerTestOneInput once over every
// file given, or every file under each directory given (in name order), so a normal test run
// replays a target's seed corpus and regression inputs. A reader's crash or sanitizer report
// kills the process, and that fails the test; so does a corpus with no inputs (a wrong path).
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);

namespace {

namespace fs = std::filesystem;

std::vector<std::string> inputs_of(const std::string& arg) {
  std::vector<std::string> files;
  if (fs::is_directory(arg)) {
    for (const auto& entry : fs::recursive_directory_iterator(arg))
      if (entry.is_regular_file()) files.push_back(entry.path().string());
    std::sort(files.begin(), files.end());
  } else if (fs::is_regular_file(arg)) {
    files.push_back(arg);
  }
  return files;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s CORPUS_DIR|FILE...\n", argv[0]);
    return 2;
  }
  size_t ran = 0;
  for (int a = 1; a < argc; ++a) {
    const std::vector<std::string> files = inputs_of(argv[a]);
    if (files.empty()) {
      std::fprintf(stderr, "%s: %s: no inputs (expected a corpus directory or a file)\n", argv[0],
                   argv[a]);
      return 1;
    }
    for (const std::string& file : files) {
      std::ifstream in(file, std::ios::binary);
      if (!in) {
        std::fprintf(stderr, "%s: %s: cannot read\n", argv[0], file.c_str());
        return 1;
      }
      // Exactly the input's size on the heap, so ASan sees a read past its end as under libFuzzer
      // (which also passes a valid pointer for an empty input).
      const std::vector<uint8_t> data((std::istreambuf_iterator<char>(in)),
                                      std::istreambuf_iterator<char>());
      static const uint8_t empty = 0;
      if (std::getenv("EDGEVLN_FUZZ_VERBOSE")) std::fprintf(stderr, "%s\n", file.c_str());
      LLVMFuzzerTestOneInput(data.empty() ? &empty : data.data(), data.size());
      ++ran;
    }
  }
  std::printf("%s: %zu inputs ran\n", fs::path(argv[0]).filename().c_str(), ran);
  return 0;
}
