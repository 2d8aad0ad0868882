#include "eval/gzip-file.h"

#include <sys/stat.h>
#include <zlib.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>

#include "common/file-kind.h"
#include "common/strings.h"
#include "edgevln/edgevln.h"

namespace edgevln::eval {

std::string read_maybe_gzip(const std::string& path) {
  require_regular_input(path);
  gzFile f = gzopen(path.c_str(), "rb");  // zlib reads plain files transparently
  if (!f) throw Error(path + ": cannot open for reading (" + std::strerror(errno) + ")");
  std::string out;
  char buf[1 << 16];
  for (;;) {
    const int n = gzread(f, buf, sizeof buf);
    if (n < 0) {
      int code = 0;
      const std::string msg = gzerror(f, &code);
      gzclose(f);
      throw Error(path + ": gzip read failed (" + msg + ")");
    }
    if (n == 0) break;
    out.append(buf, static_cast<size_t>(n));
  }
  gzclose(f);
  return out;
}

void write_maybe_gzip(const std::string& path, const std::string& data) {
  require_replaceable_output(path);
  const std::string tmp = path + ".tmp";
  // A failed write (a full disk) says why and takes its temporary away with it, so that the
  // space it held is free again and no reader finds it.
  const auto fail = [&](const std::string& what) {
    const std::string why = std::strerror(errno ? errno : EIO);
    std::remove(tmp.c_str());
    throw Error(path + ": " + what + " (" + why + ")");
  };
  errno = 0;
  if (ends_with(path, ".gz")) {
    gzFile f = gzopen(tmp.c_str(), "wb6");
    if (!f) fail("cannot open " + tmp + " for writing");
    size_t done = 0;
    while (done < data.size()) {
      const unsigned chunk = static_cast<unsigned>(std::min<size_t>(data.size() - done, 1u << 20));
      if (gzwrite(f, data.data() + done, chunk) != static_cast<int>(chunk)) {
        const int saved = errno;
        gzclose(f);
        errno = saved;
        fail("gzip write failed");
      }
      done += chunk;
    }
    if (gzclose(f) != Z_OK) fail("gzip close failed");
  } else {
    FILE* f = std::fopen(tmp.c_str(), "wb");
    if (!f) fail("cannot open " + tmp + " for writing");
    const bool ok = std::fwrite(data.data(), 1, data.size(), f) == data.size();
    const int saved = errno;
    if (std::fclose(f) != 0 || !ok) {
      if (!ok) errno = saved;
      fail("write failed");
    }
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0)
    fail("cannot rename the temporary file into place");
}

bool file_exists(const std::string& path) {
  struct stat st;
  return ::stat(path.c_str(), &st) == 0;
}

void make_directories(const std::string& path) {
  if (path.empty()) return;
  std::string partial;
  for (size_t k = 0; k <= path.size(); ++k) {
    if (k == path.size() || path[k] == '/') {
      if (!partial.empty() && !file_exists(partial) && ::mkdir(partial.c_str(), 0755) != 0 &&
          errno != EEXIST)
        throw Error(partial + ": cannot create directory (" + std::strerror(errno) + ")");
    }
    if (k < path.size()) partial += path[k];
  }
}

}  // namespace edgevln::eval
