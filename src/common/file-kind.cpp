#include "common/file-kind.h"

#include <sys/stat.h>

#include "edgevln/edgevln.h"

namespace edgevln {
namespace {

const char* kind_of(mode_t mode) {
  if (S_ISDIR(mode)) return "a directory";
  if (S_ISFIFO(mode)) return "a FIFO (named pipe)";
  if (S_ISCHR(mode)) return "a character device";
  if (S_ISBLK(mode)) return "a block device";
  if (S_ISSOCK(mode)) return "a socket";
  return "not a regular file";
}

}  // namespace

void require_regular_input(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0 || S_ISREG(st.st_mode)) return;
  throw Error(path + ": is " + kind_of(st.st_mode) + ", expected a regular file");
}

void require_replaceable_output(const std::string& path) {
  struct stat st {};
  if (::lstat(path.c_str(), &st) != 0 || S_ISREG(st.st_mode) || S_ISLNK(st.st_mode)) return;
  throw Error(path + ": is " + kind_of(st.st_mode) +
              "; outputs are written as regular files and never replace one");
}

}  // namespace edgevln
