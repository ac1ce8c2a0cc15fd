#pragma once
// Pose text conventions used by the capture formats.
//  - TUM RGB-D: "timestamp tx ty tz qx qy qz qw", the camera pose in the world, i.e.
//    world_from_camera (translation = camera centre in world, quaternion Hamilton x,y,z,w).
//  - Open3D / ICL-NUIM trajectory.log: per frame a line "id id next" then a 4x4 row-major
//    matrix, also world_from_camera.
//  - Camera axes everywhere are OpenCV's: x right, y down, z forward (optical axis).

#include <array>
#include <string>

#include "absl/status/statusor.h"
#include "core/geometry/rigid3.h"

namespace a3d {

// Builds world_from_camera from TUM's 7 numbers (tx ty tz qx qy qz qw). The quaternion must
// have a norm within 1e-3 of 1 (TUM files carry 4 decimals), else InvalidArgument.
absl::StatusOr<Rigid3d> RigidFromTum(const std::array<double, 7>& tx_ty_tz_qx_qy_qz_qw);
std::array<double, 7> RigidToTum(const Rigid3d& world_from_camera);

}  // namespace a3d
