#pragma once
// The visible 2D region of every ROI in a rendered frame, from the per-pixel face ids.

#include <map>
#include <vector>

#include <opencv2/core.hpp>

#include "core/sim/scene.h"

namespace a3d::sim {

// For every ROI with at least `min_pixels` visible pixels in `face_id` (CV_32S, -1 none),
// the convex hull of those pixels (pixel corners, so a fully visible quad gives its
// outline). Occluded parts are excluded; the hull of a partly occluded front is convex
// even when the visible part is not (documented in docs/formats.md).
std::map<int, std::vector<cv::Point2f>> VisibleRoiPolygons(const cv::Mat& face_id, const SceneMesh& mesh,
                                                           int min_pixels = 30);

// Marks in `seen` (one flag per face) the faces visible in `face_id` at valid depth.
void MarkVisibleFaces(const cv::Mat& face_id, const cv::Mat& valid_mask, std::vector<uint8_t>* seen);

}  // namespace a3d::sim
