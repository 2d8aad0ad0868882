// SHA-256 (FIPS 180-4), for naming the exact backbone files a stop head was trained on.
#pragma once

#include <cstdint>
#include <string>

namespace edgevln {

std::string sha256_hex(const void* data, size_t size);
// The file's digest, read in blocks; throws naming the file.
std::string sha256_file(const std::string& path);

}  // namespace edgevln
