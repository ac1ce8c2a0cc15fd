#include "client/capture/gaze_proto.h"

#include <limits>

namespace a3d::client {
namespace pb = ::attention3d::v1;
namespace {

pb::EyeData EyeToProto(const EyeSample& eye) {
  pb::EyeData out;
  out.set_valid(eye.valid);
  out.set_has_gaze_px(eye.gaze_px.has_value());
  if (eye.gaze_px) {
    out.set_x_px(eye.gaze_px->x());
    out.set_y_px(eye.gaze_px->y());
  }
  out.set_pupil_diameter_mm(eye.pupil_diameter_mm);
  out.set_has_origin(eye.gaze_origin_mm.has_value());
  if (eye.gaze_origin_mm) {
    out.set_origin_x_mm(eye.gaze_origin_mm->x());
    out.set_origin_y_mm(eye.gaze_origin_mm->y());
    out.set_origin_z_mm(eye.gaze_origin_mm->z());
  }
  out.set_has_direction(eye.gaze_direction.has_value());
  if (eye.gaze_direction) {
    out.set_dir_x(eye.gaze_direction->x());
    out.set_dir_y(eye.gaze_direction->y());
    out.set_dir_z(eye.gaze_direction->z());
  }
  return out;
}

}  // namespace

pb::GazeSample GazeToProto(const GazeSample& sample) {
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  pb::GazeSample out;
  out.set_timestamp_ns(sample.timestamp_ns);
  out.set_valid(sample.valid);
  out.set_x_px(sample.valid ? sample.gaze_px.x() : kNaN);
  out.set_y_px(sample.valid ? sample.gaze_px.y() : kNaN);
  if (sample.left) *out.mutable_left() = EyeToProto(*sample.left);
  if (sample.right) *out.mutable_right() = EyeToProto(*sample.right);
  return out;
}

}  // namespace a3d::client
