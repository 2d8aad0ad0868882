// How a backbone trained here is run: the driver settings and the camera it was trained with.
// Training, the demo and evaluation of the shipped reference model all take them from here.
#pragma once

#include <edgevln/edgevln.h>

#include "sim/camera.h"

namespace edgevln::train {

// Decoding constrained to 4-action answers, as StreamVLN's trained model answers (the losses
// are taken over the grammar's tokens only); the rest are the driver's defaults.
DriverOptions reference_driver_options();

// 160x120 at StreamVLN's 79 degree HFOV: the tower sees 112x112, so a larger frame only costs
// rendering time.
sim::CameraConfig reference_camera();

}  // namespace edgevln::train
