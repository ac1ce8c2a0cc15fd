#include "core/util/logging.h"

#include <cstdio>

#include "spdlog/sinks/stdout_color_sinks.h"

namespace a3d {

void SetLogLevel(LogLevel level) {
  switch (level) {
    case LogLevel::kDebug: spdlog::set_level(spdlog::level::debug); break;
    case LogLevel::kInfo: spdlog::set_level(spdlog::level::info); break;
    case LogLevel::kWarning: spdlog::set_level(spdlog::level::warn); break;
    case LogLevel::kError: spdlog::set_level(spdlog::level::err); break;
    case LogLevel::kOff: spdlog::set_level(spdlog::level::off); break;
  }
}

bool ParseLogLevel(std::string_view text, LogLevel* level) {
  if (text == "debug") *level = LogLevel::kDebug;
  else if (text == "info") *level = LogLevel::kInfo;
  else if (text == "warn" || text == "warning") *level = LogLevel::kWarning;
  else if (text == "error") *level = LogLevel::kError;
  else if (text == "off") *level = LogLevel::kOff;
  else return false;
  return true;
}

void InitLoggingFromEnvironment() {
  // Logs go to stderr so that command output on stdout (JSON, tables) stays clean.
  spdlog::set_default_logger(spdlog::stderr_color_mt("a3d"));
  spdlog::set_pattern("%^[%L]%$ %v");
  LogLevel level = LogLevel::kInfo;
  if (const char* env = std::getenv("A3D_LOG_LEVEL")) {
    if (!ParseLogLevel(env, &level)) {
      spdlog::warn("A3D_LOG_LEVEL='{}' is not one of debug|info|warn|error|off", env);
    }
  }
  SetLogLevel(level);
}

void CheckFailed(const char* file, int line, const char* condition) {
  std::fprintf(stderr, "%s:%d: CHECK failed: %s\n", file, line, condition);
  std::abort();
}

}  // namespace a3d
