# ROIs (issue 8): the labs' ROI definitions (roi_definitions.json), and detection of the ROIs' reference images in the scan's video (detect-rois).
# OpenCV stays PRIVATE: the headers expose Eigen and plain buffers.
a3d_module(NAME roi_definitions
  SOURCES roi_definitions.cc
  PUBLIC_DEPS a3d_util
  PRIVATE_DEPS nlohmann_json::nlohmann_json)

a3d_module(NAME roi_detection
  SOURCES roi_detection.cc
  PUBLIC_DEPS a3d_features a3d_roi_definitions a3d_util Eigen3::Eigen
  PRIVATE_DEPS opencv_core opencv_imgproc opencv_features2d opencv_flann opencv_calib3d)

a3d_test(NAME roi_detection_test
  SOURCES roi_detection_test.cc roi_definitions_test.cc
  DEPS a3d_roi_detection a3d_roi_definitions opencv_core opencv_imgproc opencv_imgcodecs)

# ROIs on the mesh (issue 8, project-rois): 2D ROI polygons of camera views voted onto the
# mesh faces (visibility by Embree ray casts through core/raycast), connected components,
# manual 3D ROIs.
a3d_module(NAME roi_projection
  SOURCES roi_projection.cc roi_regions.cc
  PUBLIC_DEPS a3d_raycast a3d_mesh a3d_camera a3d_geometry a3d_util absl::flat_hash_map Eigen3::Eigen)

a3d_test(NAME roi_projection_test
  SOURCES roi_projection_test.cc
  DEPS a3d_roi_projection)

# ROI placements (issue 8, docs/rois.md "Propagation"): detections lifted onto the mesh as 3D
# quads, merged across frames, and their visible outlines in every frame with a pose; the
# appearance check that confirms a placement detected in one frame in the others; the package
# fronts the mesh proposes and the reference each shows (the front search).
a3d_module(NAME roi_placement
  SOURCES roi_placement.cc placement_appearance.cc front_proposals.cc
  PUBLIC_DEPS a3d_raycast a3d_mesh a3d_camera a3d_features a3d_geometry a3d_util absl::flat_hash_map Eigen3::Eigen
  PRIVATE_DEPS opencv_core opencv_imgproc)

a3d_test(NAME roi_placement_test
  SOURCES roi_placement_test.cc placement_appearance_test.cc front_proposals_test.cc
  DEPS a3d_roi_placement opencv_core opencv_imgproc)
