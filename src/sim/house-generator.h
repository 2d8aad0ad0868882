// Seeded procedural houses about the size of R2R's: a hallway with rooms on both sides, an
// optional open living room at one end, doors between rooms, furniture landmarks of real
// sizes. The same house number gives the same house on every machine.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "sim/house.h"

namespace edgevln::sim {

// Seed of house number n (scene "edgevln/house_NNNN").
uint64_t house_seed(int number);
House generate_house(int number);

// Every furniture name the generator places, and every colour name it gives furniture or
// walls (the object palette first), each once, in a fixed order: the class lists of the
// renderer's surface labels.
const std::vector<std::string>& furniture_names();
const std::vector<std::string>& colour_names();

}  // namespace edgevln::sim
