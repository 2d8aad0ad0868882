// Inputs only from regular files, outputs only over regular files: a FIFO given as data fails at
// once instead of blocking, and an output never replaces a FIFO, device or directory.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdlib>
#include <functional>
#include <string>

#include "common/append-file.h"
#include "common/atomic-file.h"
#include "common/file-kind.h"
#include "common/sha256.h"
#include "edgevln/edgevln.h"

namespace edgevln {
namespace {

std::string scratch(const std::string& name) {
  const char* t = std::getenv("EDGEVLN_TEST_TMP");
  const std::string dir = std::string(t ? t : "/tmp") + "/file-kind/" + name;
  std::system(("rm -rf '" + dir + "' && mkdir -p '" + dir + "'").c_str());
  return dir;
}

std::string error_of(const std::function<void()>& call) {
  try {
    call();
  } catch (const Error& e) {
    return e.what();
  }
  return "no error";
}

bool is_fifo(const std::string& path) {
  struct stat st {};
  return ::lstat(path.c_str(), &st) == 0 && S_ISFIFO(st.st_mode);
}

TEST(FileKind, AFifoIsRefusedAsInputWithoutBlocking) {
  const std::string dir = scratch("fifo-in");
  const std::string fifo = dir + "/pipe";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  // Opening a FIFO for reading would block until a writer came: these return at once.
  EXPECT_EQ(error_of([&] { read_file(fifo); }),
            fifo + ": is a FIFO (named pipe), expected a regular file");
  EXPECT_NE(error_of([&] { sha256_file(fifo); }).find("is a FIFO"), std::string::npos);
  EXPECT_NE(error_of([&] { read_file(dir); }).find("is a directory"), std::string::npos);
  EXPECT_NE(error_of([&] { read_file("/dev/zero"); }).find("is a character device"),
            std::string::npos);
  EXPECT_NO_THROW(require_regular_input(dir + "/missing"));  // the reader names it
}

TEST(FileKind, OutputsNeverReplaceAFifoOrADirectory) {
  const std::string dir = scratch("fifo-out");
  const std::string fifo = dir + "/pipe";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_NE(error_of([&] {
              write_file_atomic(fifo, "x");
            }).find("is a FIFO (named pipe); outputs are written as regular files"),
            std::string::npos);
  EXPECT_TRUE(is_fifo(fifo)) << "the FIFO was replaced";
  EXPECT_NE(error_of([&] { append_durably(fifo, "x", 1); }).find("is a FIFO"), std::string::npos);
  EXPECT_NE(error_of([&] { write_file_atomic(dir, "x"); }).find("is a directory"),
            std::string::npos);
  EXPECT_NE(error_of([&] { write_file_atomic("/dev/null", "x"); }).find("character device"),
            std::string::npos);
  // A regular file and a link are replaced as before.
  write_file_atomic(dir + "/plain", "one");
  ASSERT_EQ(::symlink((dir + "/plain").c_str(), (dir + "/link").c_str()), 0);
  write_file_atomic(dir + "/link", "two");
  EXPECT_EQ(read_file(dir + "/link"), "two");
  EXPECT_EQ(read_file(dir + "/plain"), "one");
}

}  // namespace
}  // namespace edgevln
