#pragma once
// A small synthetic data set in the layout a3d-sim writes (D/groundtruth/...), for the
// evaluator's tests: a wall with two ROI quads and an unseen floor, a scan and one
// participant's ETG camera path, gaze truth, 2D ROI polygons and the true AOI statistics.

#include <filesystem>
#include <vector>

#include "core/eval/result_tables.h"
#include "core/mesh/triangle_mesh.h"
#include "core/scan/scan.h"

namespace a3d::testing {

// Wall y = 2 (x 0..4, z 0..2; faces 0-1), ROI 1 at x 1..1.5 and ROI 2 at x 2.5..3
// (z 1..1.5, y = 1.99; faces 2-3 and 4-5), floor z = 0 (faces 6-7, visible = 0).
TriangleMesh TestScene();

// `count` poses at 30 Hz moving along +x from (0.5, 0.5, 1.5), `step_m` apart, looking at
// the wall (+y); timestamps start at `start_ns`.
std::vector<TimedPose> StraightTrajectory(int count, double step_m, int64_t start_ns = 1'000'000'000);

// Gaze samples of participant "p01": one per camera pose of `camera`, at the ROI centres,
// the wall, nothing (every 10th sample) and a few blinks.
std::vector<GazeTruthSample> TestGazeTruth(const std::vector<TimedPose>& camera);

// Writes D/groundtruth/ (scene.ply, rois.json, scan_trajectory.txt, roi2d.csv,
// aoi_stats.json, recordings/p01/{camera_trajectory.txt, gaze_truth.csv}) into `data_dir`.
void WriteTestDataSet(const std::filesystem::path& data_dir);

}  // namespace a3d::testing
