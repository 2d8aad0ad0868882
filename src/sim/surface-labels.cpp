#include "sim/surface-labels.h"

#include <algorithm>

#include "sim/house-generator.h"

namespace edgevln::sim {
namespace {

uint8_t index_in(const std::vector<std::string>& names, const std::string& name, int offset) {
  const auto it = std::find(names.begin(), names.end(), name);
  if (it == names.end()) return kNoLabel;
  return static_cast<uint8_t>(offset + (it - names.begin()));
}

}  // namespace

int surface_class_count() {
  return kFirstFurnitureClass + static_cast<int>(furniture_names().size());
}

std::string surface_class_name(int surface) {
  static const char* fixed[] = {"floor", "ceiling", "wall", "door frame"};
  if (surface >= 0 && surface < kFirstFurnitureClass) return fixed[surface];
  if (surface >= kFirstFurnitureClass && surface < surface_class_count())
    return furniture_names()[static_cast<size_t>(surface - kFirstFurnitureClass)];
  return "none";
}

uint8_t furniture_class(const std::string& name) {
  return index_in(furniture_names(), name, kFirstFurnitureClass);
}

int colour_class_count() {
  return static_cast<int>(colour_names().size());
}

uint8_t colour_class(const std::string& name) {
  return index_in(colour_names(), name, 0);
}

}  // namespace edgevln::sim
