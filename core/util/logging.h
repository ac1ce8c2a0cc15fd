#pragma once
// Logging goes through spdlog; library code logs, it never prints or exits.
// CHECK is for invariants (programming errors), never for bad input.

#include <cstdlib>
#include <string_view>

#include "spdlog/spdlog.h"

namespace a3d {

enum class LogLevel { kDebug, kInfo, kWarning, kError, kOff };

// Sets the global log level; the default is kInfo (A3D_LOG_LEVEL=debug|info|warn|error|off).
void SetLogLevel(LogLevel level);
// Parses "debug", "info", "warn", "error", "off"; returns false for anything else.
bool ParseLogLevel(std::string_view text, LogLevel* level);
// Reads A3D_LOG_LEVEL once; call early in main(). Logs go to stderr.
void InitLoggingFromEnvironment();

[[noreturn]] void CheckFailed(const char* file, int line, const char* condition);

}  // namespace a3d

#define A3D_LOG_DEBUG(...) ::spdlog::debug(__VA_ARGS__)
#define A3D_LOG_INFO(...) ::spdlog::info(__VA_ARGS__)
#define A3D_LOG_WARN(...) ::spdlog::warn(__VA_ARGS__)
#define A3D_LOG_ERROR(...) ::spdlog::error(__VA_ARGS__)

#define A3D_CHECK(condition) \
  ((condition) ? (void)0 : ::a3d::CheckFailed(__FILE__, __LINE__, #condition))
