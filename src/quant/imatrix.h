// Importance matrices for llama.cpp's quantizers: llama-imatrix's GGUF output
// (<tensor>.in_sum2 / <tensor>.counts) or its legacy .dat file.
#pragma once

#include <map>
#include <string>
#include <vector>

namespace edgevln::quant {

// tensor name -> one weight per input column (mean squared activation).
using ImportanceMatrix = std::map<std::string, std::vector<float>>;

ImportanceMatrix load_imatrix(const std::string& path);

}  // namespace edgevln::quant
