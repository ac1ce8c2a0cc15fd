# core/: the pure algorithm library, one target per module, in this order (each links only
# earlier ones; see docs/architecture.md):
#   util -> geometry -> camera -> scan -> capture -> importers -> mesh -> raycast -> eval -> sim
foreach(module util geometry camera scan capture importers mesh raycast eval sim)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()
