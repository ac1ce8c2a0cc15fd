a3d_module(NAME util
  SOURCES status.cc logging.cc progress.cc file_io.cc delimited_text.cc timing_stats.cc text_position.cc
          sha256.cc
  PUBLIC_DEPS absl::status absl::statusor absl::strings spdlog::spdlog
  PRIVATE_DEPS ZLIB::ZLIB OpenSSL::Crypto)

a3d_test(NAME util_test
  SOURCES util_test.cc sha256_test.cc
  DEPS a3d_util)
