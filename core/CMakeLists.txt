# core/: the pure algorithm library, one target per module, in this order (each links only
# earlier ones; see docs/architecture.md):
#   util -> geometry -> camera -> scan -> capture -> importers
add_subdirectory(util)
add_subdirectory(geometry)
add_subdirectory(camera)
add_subdirectory(scan)
add_subdirectory(capture)
add_subdirectory(importers)
