# Sources of the device importers; one file per device family.
set(A3D_IMPORTER_SOURCES
  detect.cc
  neon_native.cc
  pupil_cloud_csv.cc
  importer_util.cc
  json_records.cc
  tobii_glasses2.cc
  tobii_glasses3.cc
  pupil_core.cc
  generic_gaze_table.cc
)
set(A3D_IMPORTER_TESTS
  neon_native_test.cc
  pupil_cloud_csv_test.cc
  importer_test_util.cc
  importer_util_test.cc
  tobii_glasses2_test.cc
  tobii_glasses3_test.cc
  pupil_core_test.cc
  generic_gaze_table_test.cc
)
if(A3D_IMPORTER_SOURCES)
  a3d_module(NAME importers
    SOURCES ${A3D_IMPORTER_SOURCES}
    PUBLIC_DEPS a3d_capture
    PRIVATE_DEPS nlohmann_json::nlohmann_json ZLIB::ZLIB fmt::fmt)
endif()
if(A3D_IMPORTER_TESTS)
  a3d_test(NAME importers_test SOURCES ${A3D_IMPORTER_TESTS} DEPS a3d_importers)
endif()
