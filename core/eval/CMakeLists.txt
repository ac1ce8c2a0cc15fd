# a3d_eval_aoi: AOI statistics (dwells, fixations, first fixation) and their JSON form.
# Separate from a3d_eval and depending only on a3d_util + nlohmann_json, so that what needs
# only the statistics (the simulator writing the true aoi_stats.json, the analytics stage)
# can link it without the evaluator's mesh, Embree and OpenCV dependencies.
a3d_module(NAME eval_aoi
  SOURCES aoi_stats.cc json_text.cc
  PUBLIC_DEPS a3d_util nlohmann_json::nlohmann_json)

# a3d_eval: the evaluator of pipeline results against the synthetic ground truth.
a3d_module(NAME eval
  SOURCES alignment.cc statistics.cc trajectory_metrics.cc localization_metrics.cc polygon_iou.cc
          result_tables.cc gaze_metrics.cc roi2d_metrics.cc aoi_compare.cc mesh_metrics.cc
          roi3d_metrics.cc metrics_json.cc dataset_layout.cc evaluate.cc groundtruth_results.cc
          observed_surface.cc fixation_metrics.cc roi_definition_ids.cc
  PUBLIC_DEPS a3d_eval_aoi a3d_roi_definitions a3d_scan a3d_capture a3d_raycast nlohmann_json::nlohmann_json
              absl::flat_hash_set
  PRIVATE_DEPS opencv_core opencv_imgproc)

a3d_test(NAME eval_test
  SOURCES aoi_stats_test.cc trajectory_metrics_test.cc roi2d_metrics_test.cc gaze_metrics_test.cc
          mesh_metrics_test.cc result_tables_test.cc evaluate_test.cc eval_testing.cc
          observed_surface_test.cc fixation_metrics_test.cc
  DEPS a3d_eval)
