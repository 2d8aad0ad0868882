#include "train/learning-curve.h"

#include <edgevln/edgevln.h>

#include <nlohmann/json.hpp>

#include "common/append-file.h"
#include "common/atomic-file.h"

namespace edgevln::train {

void keep_curve_before(const std::string& path, const std::string& key, int64_t first_dropped,
                       const std::string& out_dir) {
  std::string kept;
  for (const std::string& line : read_complete_lines(path, true)) {
    if (line.empty()) continue;
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(line);
    } catch (const nlohmann::json::exception& e) {
      throw Error(path + ": a line that is not JSON (" + e.what() + "); remove " + out_dir +
                  " to start over");
    }
    if (j.value(key, int64_t{-1}) < first_dropped) kept += line + "\n";
  }
  write_file_atomic(path, kept);
}

}  // namespace edgevln::train
