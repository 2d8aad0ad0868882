// Files that grow by appends that are durable when the call returns: a run killed at any
// moment leaves whole records, plus at most one torn tail that the reader cuts off.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace edgevln {

// Appends `size` bytes and fsyncs them (creating the file).
void append_durably(const std::string& path, const void* data, size_t size);
// The complete lines of a file (missing file: none); a last line without its newline, the
// tail of a killed write, is left out, and with `repair` cut off the file.
std::vector<std::string> read_complete_lines(const std::string& path, bool repair);
// Cuts a file back to `size` bytes (a record whose index line never landed).
void truncate_file(const std::string& path, uint64_t size);

}  // namespace edgevln
