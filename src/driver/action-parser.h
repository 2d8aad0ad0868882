// StreamVLN's parse rule: every match of STOP|↑|←|→ in the generated text, in order; no match
// means STOP.
#pragma once

#include <edgevln/edgevln.h>

#include <string>
#include <vector>

namespace edgevln::driver {

std::vector<Action> parse_actions(const std::string& text);

}  // namespace edgevln::driver
