#include "train/reference-model.h"

namespace edgevln::train {

DriverOptions reference_driver_options() {
  DriverOptions o;
  o.constrain_to_actions = true;
  o.min_chunk_actions = o.max_chunk_actions = 4;
  return o;
}

sim::CameraConfig reference_camera() {
  sim::CameraConfig c;
  c.width = 160;
  c.height = 120;
  return c;
}

}  // namespace edgevln::train
