# ROIs on the mesh (issue 8, project-rois): 2D ROI polygons of camera views voted onto the
# mesh faces (visibility by Embree ray casts through core/raycast), connected components,
# manual 3D ROIs.
a3d_module(NAME roi_projection
  SOURCES roi_projection.cc roi_regions.cc
  PUBLIC_DEPS a3d_raycast a3d_mesh a3d_camera a3d_geometry a3d_util absl::flat_hash_map Eigen3::Eigen)

a3d_test(NAME roi_projection_test
  SOURCES roi_projection_test.cc
  DEPS a3d_roi_projection)
