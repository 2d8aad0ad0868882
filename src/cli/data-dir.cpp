#include "cli/data-dir.h"

#include <edgevln/edgevln.h>

#include <cstdlib>
#include <filesystem>
#include <system_error>

namespace edgevln::cli {

namespace {

namespace fs = std::filesystem;

constexpr const char* kDataDirVariable = "EDGEVLN_DATA_DIR";

struct Candidate {
  fs::path dir;
  std::string origin;  // how `dir` was chosen, for messages
};

// The one place that decides where the data folder is.
Candidate candidate() {
  if (const char* env = std::getenv(kDataDirVariable); env && *env)
    return {fs::path(env), std::string("given by ") + kDataDirVariable};
  std::error_code error;
  const fs::path exe = fs::read_symlink("/proc/self/exe", error);
  if (error)
    throw Error(std::string("/proc/self/exe: cannot read the executable's path (") +
                error.message() + "), so the shipped data cannot be found: set " +
                kDataDirVariable + " to the folder holding reference-model/ and bench-episode/");
  return {(exe.parent_path() / ".." / "share" / "edgevln").lexically_normal(),
          "the install prefix's share/edgevln, from the executable " + exe.string()};
}

}  // namespace

std::string data_path(const std::string& name) {
  const Candidate c = candidate();
  std::error_code error;
  if (!fs::is_directory(c.dir, error))
    throw Error(c.dir.string() + ": no shipped data folder there (" + c.origin + "); set " +
                kDataDirVariable + " to the folder holding reference-model/ and bench-episode/");
  const fs::path path = c.dir / name;
  if (!fs::exists(path, error))
    throw Error(path.string() + ": not found in the shipped data folder (" + c.origin + "; " +
                kDataDirVariable + " overrides)");
  return fs::canonical(path).string();
}

std::string data_path_for_help(const std::string& name) {
  try {
    return data_path(name);
  } catch (const Error&) {
    try {
      return (candidate().dir / name).string() + ", not found; " + kDataDirVariable + " overrides";
    } catch (const Error&) {
      return std::string("not found: set ") + kDataDirVariable;
    }
  }
}

}  // namespace edgevln::cli
