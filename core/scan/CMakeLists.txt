# Placeholder until the scan I/O sources land.
add_library(a3d_scan INTERFACE)
target_link_libraries(a3d_scan INTERFACE a3d_camera)
