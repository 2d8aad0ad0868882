// A trainer's curve.jsonl (one JSON object per line) on resuming: the lines its checkpoint does
// not cover are redone, so they are dropped first.
#pragma once

#include <cstdint>
#include <string>

namespace edgevln::train {

// Keeps the lines whose integer `key` is below `first_dropped` (and drops a torn last line),
// rewriting the file atomically; throws naming the file (and `out_dir`, to start over) when a
// line is not JSON. A missing file stays missing.
void keep_curve_before(const std::string& path, const std::string& key, int64_t first_dropped,
                       const std::string& out_dir);

}  // namespace edgevln::train
