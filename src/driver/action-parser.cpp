#include "driver/action-parser.h"

#include <cstring>

namespace edgevln::driver {

std::vector<Action> parse_actions(const std::string& text) {
  struct Pattern {
    const char* text;
    Action action;
  };
  static const Pattern patterns[] = {{"STOP", Action::Stop},
                                     {"\xE2\x86\x91", Action::Forward},
                                     {"\xE2\x86\x90", Action::TurnLeft},
                                     {"\xE2\x86\x92", Action::TurnRight}};
  std::vector<Action> actions;
  size_t i = 0;
  while (i < text.size()) {
    bool matched = false;
    for (const auto& p : patterns) {
      const size_t n = std::strlen(p.text);
      if (text.compare(i, n, p.text) == 0) {
        actions.push_back(p.action);
        i += n;
        matched = true;
        break;
      }
    }
    if (!matched) ++i;
  }
  if (actions.empty()) actions.push_back(Action::Stop);
  return actions;
}

}  // namespace edgevln::driver
