# Sources of the device importers; one file per device family.
set(A3D_IMPORTER_SOURCES
)
set(A3D_IMPORTER_TESTS
)
if(A3D_IMPORTER_SOURCES)
  a3d_module(NAME importers
    SOURCES ${A3D_IMPORTER_SOURCES}
    PUBLIC_DEPS a3d_capture
    PRIVATE_DEPS nlohmann_json::nlohmann_json)
endif()
if(A3D_IMPORTER_TESTS)
  a3d_test(NAME importers_test SOURCES ${A3D_IMPORTER_TESTS} DEPS a3d_importers)
endif()
