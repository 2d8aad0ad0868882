#include "common/append-file.h"

#include <edgevln/edgevln.h>
#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "common/atomic-file.h"
#include "common/file-kind.h"

namespace edgevln {

void append_durably(const std::string& path, const void* data, size_t size) {
  require_regular_input(path);
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
  if (fd < 0) throw Error(path + ": cannot open for appending (" + std::strerror(errno) + ")");
  const auto* bytes = static_cast<const char*>(data);
  size_t done = 0;
  while (done < size) {
    const ssize_t n = ::write(fd, bytes + done, size - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      const std::string why = std::strerror(errno);
      ::close(fd);
      throw Error(path + ": write failed (" + why + ")");
    }
    done += static_cast<size_t>(n);
  }
  if (::fsync(fd) != 0) {
    const std::string why = std::strerror(errno);
    ::close(fd);
    throw Error(path + ": fsync failed (" + why + ")");
  }
  ::close(fd);
}

std::vector<std::string> read_complete_lines(const std::string& path, bool repair) {
  std::vector<std::string> lines;
  if (::access(path.c_str(), F_OK) != 0) return lines;
  const std::string text = read_file(path);
  const size_t last_nl = text.rfind('\n');
  const size_t complete = last_nl == std::string::npos ? 0 : last_nl + 1;
  if (complete < text.size() && repair) truncate_file(path, complete);
  size_t start = 0;
  while (start < complete) {
    const size_t end = text.find('\n', start);
    lines.push_back(text.substr(start, end - start));
    start = end + 1;
  }
  return lines;
}

void truncate_file(const std::string& path, uint64_t size) {
  if (::truncate(path.c_str(), static_cast<off_t>(size)) != 0)
    throw Error(path + ": cannot truncate to " + std::to_string(size) + " bytes (" +
                std::strerror(errno) + ")");
}

}  // namespace edgevln
