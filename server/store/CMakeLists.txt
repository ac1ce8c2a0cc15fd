# a3d_server_store: SQLite connection + migrations, the content-addressed blob store and
# resumable upload staging. SQLite stays PRIVATE: headers expose only the standard library
# and abseil.
add_library(a3d_server_store STATIC
  database.cc
  blob_store.cc
  upload_staging.cc
  file_sync.cc)
target_include_directories(a3d_server_store PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(a3d_server_store
  PUBLIC a3d_util absl::status absl::statusor
  PRIVATE SQLite::SQLite3 Threads::Threads)
target_compile_options(a3d_server_store PRIVATE -Wall -Wextra -Wno-unused-parameter)

a3d_test(NAME server_store_test
  SOURCES store_test.cc
  DEPS a3d_server_store)
