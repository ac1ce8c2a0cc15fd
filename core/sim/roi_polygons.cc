#include "core/sim/roi_polygons.h"

#include <opencv2/imgproc.hpp>

namespace a3d::sim {

std::map<int, std::vector<cv::Point2f>> VisibleRoiPolygons(const cv::Mat& face_id, const SceneMesh& mesh,
                                                           int min_pixels) {
  std::map<int, std::vector<cv::Point2f>> corners_by_roi;
  std::map<int, int> pixel_count;
  for (int r = 0; r < face_id.rows; ++r) {
    const int* row = face_id.ptr<int>(r);
    for (int c = 0; c < face_id.cols; ++c) {
      if (row[c] < 0) continue;
      const int roi = mesh.face_roi[row[c]];
      if (roi < 0) continue;
      ++pixel_count[roi];
      // Only boundary pixels can be hull vertices; their four corners bound the pixel area.
      const bool boundary = r == 0 || c == 0 || r == face_id.rows - 1 || c == face_id.cols - 1 ||
                            row[c - 1] < 0 || row[c + 1] < 0 || mesh.face_roi[row[c - 1]] != roi ||
                            mesh.face_roi[row[c + 1]] != roi || face_id.at<int>(r - 1, c) < 0 ||
                            face_id.at<int>(r + 1, c) < 0 || mesh.face_roi[face_id.at<int>(r - 1, c)] != roi ||
                            mesh.face_roi[face_id.at<int>(r + 1, c)] != roi;
      if (!boundary) continue;
      auto& corners = corners_by_roi[roi];
      const float x = c - 0.5f, y = r - 0.5f;
      corners.insert(corners.end(), {{x, y}, {x + 1, y}, {x + 1, y + 1}, {x, y + 1}});
    }
  }
  std::map<int, std::vector<cv::Point2f>> polygons;
  for (auto& [roi, corners] : corners_by_roi) {
    if (pixel_count[roi] < min_pixels) continue;
    std::vector<cv::Point2f> hull;
    cv::convexHull(corners, hull);
    polygons[roi] = std::move(hull);
  }
  return polygons;
}

void MarkVisibleFaces(const cv::Mat& face_id, const cv::Mat& valid_mask, std::vector<uint8_t>* seen) {
  for (int r = 0; r < face_id.rows; ++r) {
    const int* ids = face_id.ptr<int>(r);
    const uint8_t* valid = valid_mask.ptr<uint8_t>(r);
    for (int c = 0; c < face_id.cols; ++c) {
      if (ids[c] >= 0 && valid[c]) (*seen)[ids[c]] = 1;
    }
  }
}

}  // namespace a3d::sim
