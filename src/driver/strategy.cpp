#include <edgevln/edgevln.h>

namespace edgevln {

const char* strategy_name(DriverOptions::Strategy strategy) {
  switch (strategy) {
    case DriverOptions::Strategy::Faithful:
      return "faithful";
    case DriverOptions::Strategy::Fast:
      return "fast";
    case DriverOptions::Strategy::Pipelined:
      return "pipelined";
  }
  return "unknown";
}

DriverOptions::Strategy strategy_from_name(const std::string& name) {
  for (auto s : {DriverOptions::Strategy::Faithful, DriverOptions::Strategy::Fast,
                 DriverOptions::Strategy::Pipelined})
    if (name == strategy_name(s)) return s;
  throw Error("--strategy: expected faithful, fast or pipelined, got '" + name + "'");
}

}  // namespace edgevln
