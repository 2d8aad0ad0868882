#include "common/atomic-file.h"

#include "common/file-kind.h"
#include <edgevln/edgevln.h>
#include <signal.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <vector>

namespace edgevln {

namespace {
std::string errno_text() {
  return std::strerror(errno);
}

// A process killed while writing leaves its partial file; each would stay, as large as the
// file, and take a full disk's last space. Those of processes that no longer run are removed
// before another is written.
void remove_stale_partials(const std::string& path) {
  const std::filesystem::path p(path);
  const std::string prefix = p.filename().string() + ".partial.";
  std::error_code ec;
  const std::filesystem::path dir = p.has_parent_path() ? p.parent_path() : ".";
  for (const auto& entry : std::filesystem::directory_iterator(dir, ec)) {
    const std::string name = entry.path().filename().string();
    if (name.size() <= prefix.size() || name.compare(0, prefix.size(), prefix) != 0) continue;
    const std::string digits = name.substr(prefix.size());
    if (digits.size() > 9 || digits.find_first_not_of("0123456789") != std::string::npos) continue;
    const pid_t pid = static_cast<pid_t>(std::stol(digits));
    if (pid != getpid() && ::kill(pid, 0) != 0 && errno == ESRCH)
      std::filesystem::remove(entry.path(), ec);
  }
}
}  // namespace

AtomicFile::AtomicFile(const std::string& path)
    : path_(path), temp_path_(path + ".partial." + std::to_string(getpid())) {
  require_replaceable_output(path_);
  remove_stale_partials(path_);
  file_ = std::fopen(temp_path_.c_str(), "wb");
  if (!file_) throw Error(path_ + ": cannot create (" + errno_text() + ")");
}

AtomicFile::~AtomicFile() {
  if (file_) {
    std::fclose(file_);
    std::remove(temp_path_.c_str());
  }
}

void AtomicFile::write(const void* data, size_t size) {
  if (size && std::fwrite(data, 1, size, file_) != size)
    throw Error(path_ + ": write failed (" + errno_text() + ")");
}

void AtomicFile::write_zeros(size_t size) {
  static const char zeros[4096] = {};
  while (size) {
    size_t n = size < sizeof(zeros) ? size : sizeof(zeros);
    write(zeros, n);
    size -= n;
  }
}

void AtomicFile::seek(uint64_t offset) {
  if (fseeko(file_, static_cast<off_t>(offset), SEEK_SET) != 0)
    throw Error(path_ + ": seek failed (" + errno_text() + ")");
}

uint64_t AtomicFile::tell() const {
  return static_cast<uint64_t>(ftello(file_));
}

void AtomicFile::commit() {
  if (std::fflush(file_) != 0 || fsync(fileno(file_)) != 0)
    throw Error(path_ + ": flush failed (" + errno_text() + ")");
  std::fclose(file_);
  file_ = nullptr;
  if (std::rename(temp_path_.c_str(), path_.c_str()) != 0) {
    std::remove(temp_path_.c_str());
    throw Error(path_ + ": cannot rename into place (" + errno_text() + ")");
  }
}

std::string read_file(const std::string& path) {
  require_regular_input(path);
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path + ": cannot open for reading");
  std::ostringstream out;
  out << in.rdbuf();
  return out.str();
}

void write_file_atomic(const std::string& path, const std::string& contents) {
  AtomicFile file(path);
  file.write(contents.data(), contents.size());
  file.commit();
}

uint64_t file_size(const std::string& path) {
  std::error_code ec;
  auto size = std::filesystem::file_size(path, ec);
  if (ec) throw Error(path + ": cannot stat (" + ec.message() + ")");
  return size;
}

void make_directories(const std::string& path) {
  std::error_code ec;
  std::filesystem::create_directories(path, ec);
  if (ec) throw Error(path + ": cannot create directory (" + ec.message() + ")");
}

}  // namespace edgevln
