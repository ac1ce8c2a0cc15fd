#pragma once
// The neutral gaze sample as the capture stream carries it (capture.proto GazeSample).
// The server converts back in server/capture.

#include "attention3d/v1/capture.pb.h"
#include "core/capture/recording.h"

namespace a3d::client {

// Invalid samples get NaN x_px/y_px; absent per-eye fields get has_* = false, an absent
// pupil diameter NaN.
::attention3d::v1::GazeSample GazeToProto(const GazeSample& sample);

}  // namespace a3d::client
