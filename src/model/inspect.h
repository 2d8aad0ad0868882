// `edgevln inspect`: what a backbone file holds, and whether an LLM and a vision file fit.
#pragma once

#include <string>
#include <vector>

namespace edgevln::model {

struct InspectReport {
  std::string text;                 // human-readable summary of every file
  std::vector<std::string> errors;  // one line each: "FILE: field: what was expected"
};

InspectReport inspect_files(const std::vector<std::string>& paths);

// The StreamVLN action vocabulary: Qwen2 token ids of the four action strings and <|im_end|>.
struct ActionToken {
  const char* text;
  int id;
};
const std::vector<ActionToken>& streamvln_action_tokens();

}  // namespace edgevln::model
