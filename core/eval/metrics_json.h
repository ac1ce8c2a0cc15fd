#pragma once
// The JSON form of each stage's metrics, as printed by a3d-eval (docs/evaluation.md lists
// every key). Missing values (no data to compute them from) are null.

#include <nlohmann/json.hpp>

#include "core/eval/aoi_compare.h"
#include "core/eval/fixation_metrics.h"
#include "core/eval/gaze_metrics.h"
#include "core/eval/localization_metrics.h"
#include "core/eval/mesh_metrics.h"
#include "core/eval/roi2d_metrics.h"
#include "core/eval/roi3d_metrics.h"
#include "core/eval/trajectory_metrics.h"

namespace a3d {

nlohmann::json ToJson(const SimilarityTransform& transform);
nlohmann::json ToJson(const TrajectoryErrors& errors);
nlohmann::json ToJson(const MeshMetrics& metrics);
nlohmann::json ToJson(const LocalizationMetrics& metrics);
nlohmann::json ToJson(const GazeErrors& errors);
nlohmann::json ToJson(const FixationScores& scores);
nlohmann::json ToJson(const Roi2dMetrics& metrics);
nlohmann::json ToJson(const Roi3dOverlap& overlap);
nlohmann::json ToJson(const AoiComparison& comparison);

}  // namespace a3d
