// What the fuzz targets share: scratch files for the readers that only take a path, the one
// outcome of bad input that is not a finding (an exception), and quiet ggml logs.
#pragma once

#include <stdlib.h>
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "ggml.h"

namespace edgevln::fuzz {

namespace detail {

inline std::vector<std::string>& scratch_paths() {
  static std::vector<std::string> paths;
  return paths;
}

inline void remove_scratch() {
  std::error_code ec;
  for (const auto& path : scratch_paths()) std::filesystem::remove_all(path, ec);
}

inline std::string scratch_root() {
  const char* tmp = std::getenv("TMPDIR");
  const std::string root = tmp && *tmp ? tmp : "/tmp";
  std::error_code ec;
  std::filesystem::create_directories(root, ec);
  return root;
}

[[noreturn]] inline void die(const std::string& what) {
  std::fprintf(stderr, "fuzz target: %s: %s\n", what.c_str(), std::strerror(errno));
  std::abort();
}

inline void remember(const std::string& path) {
  if (scratch_paths().empty()) std::atexit(remove_scratch);
  scratch_paths().push_back(path);
}

}  // namespace detail

// Writes `size` bytes to `path` (replacing it); a failure here is the harness's, so it aborts.
inline void write_file(const std::string& path, const void* data, size_t size) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) detail::die("cannot write " + path);
  const bool ok = size == 0 || std::fwrite(data, 1, size, f) == size;
  if (std::fclose(f) != 0 || !ok) detail::die("cannot write " + path);
}

inline void write_file(const std::string& path, std::string_view bytes) {
  write_file(path, bytes.data(), bytes.size());
}

// A file of this process under $TMPDIR, made once and rewritten with every input: the readers
// that only take a path read the input from it.
inline const std::string& input_file(const uint8_t* data, size_t size) {
  static const std::string path = [] {
    std::string pattern = detail::scratch_root() + "/edgevln-fuzz-XXXXXX";
    const int fd = mkstemp(pattern.data());
    if (fd < 0) detail::die("mkstemp under " + detail::scratch_root());
    ::close(fd);
    detail::remember(pattern);
    return pattern;
  }();
  write_file(path, data, size);
  return path;
}

// A directory of this process under $TMPDIR, for the readers of a folder of files; each input
// writes the files it means and removes the others (remove_file below).
inline const std::string& input_dir() {
  static const std::string path = [] {
    std::string pattern = detail::scratch_root() + "/edgevln-fuzz-dir-XXXXXX";
    if (!mkdtemp(pattern.data())) detail::die("mkdtemp under " + detail::scratch_root());
    detail::remember(pattern);
    return pattern;
  }();
  return path;
}

inline void remove_file(const std::string& path) {
  std::error_code ec;
  std::filesystem::remove(path, ec);
}

// Open file descriptors of this process. A reader that refuses a file but keeps it open runs
// out of descriptors after about a thousand refusals (glibc keeps every FILE reachable, so
// LeakSanitizer does not see it): expect_clean counts them.
inline size_t open_descriptors() {
  size_t n = 0;
  for (auto it = std::filesystem::directory_iterator("/proc/self/fd");
       it != std::filesystem::directory_iterator(); ++it)
    ++n;
  return n;
}

namespace detail {

inline bool verbose() {
  static const bool on = [] {
    const char* v = std::getenv("EDGEVLN_FUZZ_VERBOSE");
    return v && *v && std::string(v) != "0";
  }();
  return on;
}

// Calls of expect_clean inside one another: only the outermost counts descriptors, as listing
// them costs more than many a read.
inline int& nesting() {
  static int depth = 0;
  return depth;
}

}  // namespace detail

// Runs `read`; an exception is the readers' way to refuse bad input, so it is the expected,
// clean outcome. Crashes, sanitizer reports, leaks, hangs and file descriptors left open are
// what the fuzzer looks for. EDGEVLN_FUZZ_VERBOSE=1 prints each refusal: which check an input
// reaches.
template <class F>
void expect_clean(F&& read) {
  int& depth = detail::nesting();
  const size_t descriptors = depth == 0 ? open_descriptors() : 0;
  ++depth;
  try {
    read();
  } catch (const std::exception& e) {
    if (detail::verbose()) std::fprintf(stderr, "  refused: %s\n", e.what());
  }
  if (--depth > 0) return;
  const size_t left_open = open_descriptors();
  if (left_open > descriptors) {
    std::fprintf(stderr, "fuzz target: the reader left %zu file descriptor(s) open\n",
                 left_open - descriptors);
    std::abort();
  }
}

// A property of the reader that an input broke, though nothing crashed: reported like a crash.
[[noreturn]] inline void finding(const char* what) {
  std::fprintf(stderr, "fuzz target: %s\n", what);
  std::abort();
}

// ggml's GGUF parser logs every refusal; at thousands of inputs a second that is only noise.
inline void quiet_backend_logs() {
  static const bool once = [] {
    ggml_log_set([](ggml_log_level, const char*, void*) {}, nullptr);
    return true;
  }();
  (void)once;
}

// The part of `bytes` before the first NUL and the part after it (empty when there is none):
// how the targets of several files split one input.
inline std::pair<std::string_view, std::string_view> split_at_nul(std::string_view bytes) {
  const size_t at = bytes.find('\0');
  if (at == std::string_view::npos) return {bytes, {}};
  return {bytes.substr(0, at), bytes.substr(at + 1)};
}

inline std::string_view as_view(const uint8_t* data, size_t size) {
  return {reinterpret_cast<const char*>(data), size};
}

}  // namespace edgevln::fuzz
