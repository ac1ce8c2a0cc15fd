#include "core/sim/previews.h"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"

namespace a3d::sim {
namespace {

constexpr double kPxPerMetre = 100.0;
constexpr int kMarginPx = 30;

cv::Point ToPixel(const SimScene& scene, double x, double y) {
  // x to the right, y up in the picture (so the plan is not mirrored).
  const double height = (scene.bounds_max.y() - scene.bounds_min.y()) * kPxPerMetre;
  return {kMarginPx + static_cast<int>((x - scene.bounds_min.x()) * kPxPerMetre),
          kMarginPx + static_cast<int>(height - (y - scene.bounds_min.y()) * kPxPerMetre)};
}

void DrawPath(const SimScene& scene, const std::vector<TimedPose>& path, const cv::Scalar& colour, cv::Mat* image) {
  for (size_t i = 1; i < path.size(); ++i) {
    const Eigen::Vector3d& a = path[i - 1].world_from_camera.translation;
    const Eigen::Vector3d& b = path[i].world_from_camera.translation;
    cv::line(*image, ToPixel(scene, a.x(), a.y()), ToPixel(scene, b.x(), b.y()), colour, 2, cv::LINE_AA);
  }
  // Viewing directions every 40 samples.
  for (size_t i = 0; i < path.size(); i += 40) {
    const Rigid3d& pose = path[i].world_from_camera;
    const Eigen::Vector3d tip = pose * Eigen::Vector3d(0, 0, 0.35);
    cv::arrowedLine(*image, ToPixel(scene, pose.translation.x(), pose.translation.y()), ToPixel(scene, tip.x(), tip.y()),
                    colour * 0.7, 1, cv::LINE_AA, 0, 0.3);
  }
}

cv::Mat FalseColourDepth(const cv::Mat& depth) {
  cv::Mat scaled, colour;
  depth.convertTo(scaled, CV_8U, 255.0 / 25000.0);  // 0..5 m at depth scale 5000
  cv::applyColorMap(scaled, colour, cv::COLORMAP_TURBO);
  colour.setTo(cv::Scalar(0, 0, 0), depth == 0);
  return colour;
}

absl::Status Write(const std::filesystem::path& path, const cv::Mat& image) {
  if (image.empty()) return absl::OkStatus();
  try {
    if (cv::imwrite(path.string(), image)) return absl::OkStatus();
  } catch (const cv::Exception& error) {
    return absl::InternalError(absl::StrCat(path.string(), ": ", error.what()));
  }
  return absl::InternalError(absl::StrCat(path.string(), ": cannot write preview"));
}

}  // namespace

cv::Mat DrawFloorPlan(const SimScene& scene, const std::vector<TimedPose>& scan_path,
                      const std::vector<std::vector<TimedPose>>& participant_paths) {
  const Eigen::Vector3f size = scene.bounds_max - scene.bounds_min;
  cv::Mat image(static_cast<int>(size.y() * kPxPerMetre) + 2 * kMarginPx,
                static_cast<int>(size.x() * kPxPerMetre) + 2 * kMarginPx, CV_8UC3, cv::Scalar(245, 245, 245));
  cv::rectangle(image, ToPixel(scene, scene.bounds_min.x(), scene.bounds_min.y()),
                ToPixel(scene, scene.bounds_max.x(), scene.bounds_max.y()), cv::Scalar(60, 60, 60), 3);
  for (const SimRoi& roi : scene.rois) {
    const cv::Scalar colour = cv::mean(scene.textures[roi.texture]);
    cv::line(image, ToPixel(scene, roi.corners_world[0].x(), roi.corners_world[0].y()),
             ToPixel(scene, roi.corners_world[1].x(), roi.corners_world[1].y()), colour, 6);
  }
  DrawPath(scene, scan_path, cv::Scalar(200, 90, 20), &image);
  const cv::Scalar participant_colours[] = {{40, 40, 220}, {40, 170, 40}, {180, 40, 180}, {0, 140, 255}};
  for (size_t p = 0; p < participant_paths.size(); ++p) DrawPath(scene, participant_paths[p], participant_colours[p % 4], &image);
  cv::putText(image, "scanner", {kMarginPx, image.rows - 8}, cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(200, 90, 20), 1);
  cv::putText(image, "participants", {kMarginPx + 90, image.rows - 8}, cv::FONT_HERSHEY_SIMPLEX, 0.5, participant_colours[0], 1);
  return image;
}

absl::Status WritePreviews(const SimScene& scene, const std::vector<TimedPose>& scan_path,
                           const std::vector<std::vector<TimedPose>>& participant_paths, const cv::Mat& scan_colour,
                           const cv::Mat& scan_depth, const cv::Mat& etg_frame, const std::filesystem::path& dir) {
  std::filesystem::create_directories(dir);
  if (absl::Status s = Write(dir / "floorplan.png", DrawFloorPlan(scene, scan_path, participant_paths)); !s.ok()) return s;
  if (!scan_colour.empty()) {
    cv::Mat side_by_side;
    cv::hconcat(scan_colour, FalseColourDepth(scan_depth), side_by_side);
    if (absl::Status s = Write(dir / "scan_frame.png", side_by_side); !s.ok()) return s;
  }
  return Write(dir / "etg_frame.png", etg_frame);
}

}  // namespace a3d::sim
