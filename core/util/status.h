#pragma once
// Error handling: everything input, disk or network can cause is an absl::Status.
// These macros keep call sites short without exceptions.

#include "absl/status/status.h"
#include "absl/status/statusor.h"

#define A3D_STATUS_CONCAT_INNER(a, b) a##b
#define A3D_STATUS_CONCAT(a, b) A3D_STATUS_CONCAT_INNER(a, b)

// Returns from the enclosing function when `expr` (an absl::Status) is not OK.
#define A3D_RETURN_IF_ERROR(expr)                  \
  do {                                             \
    ::absl::Status a3d_status_ = (expr);           \
    if (!a3d_status_.ok()) return a3d_status_;     \
  } while (false)

// `lhs` = value of `rexpr` (an absl::StatusOr<T>), or returns its error.
#define A3D_ASSIGN_OR_RETURN(lhs, rexpr) \
  A3D_ASSIGN_OR_RETURN_IMPL(A3D_STATUS_CONCAT(a3d_statusor_, __LINE__), lhs, rexpr)

#define A3D_ASSIGN_OR_RETURN_IMPL(statusor, lhs, rexpr) \
  auto statusor = (rexpr);                              \
  if (!statusor.ok()) return statusor.status();         \
  lhs = std::move(statusor).value()

namespace a3d {

// Prefixes the message of a non-OK status with `context` ("while reading X: ...").
absl::Status Annotate(const absl::Status& status, std::string_view context);

}  // namespace a3d

namespace a3d {
// Debian's abseil has its own absl::string_view (not std::string_view); this bridges the
// two for absl::StrCat and friends.
inline absl::string_view ToAbsl(std::string_view text) { return {text.data(), text.size()}; }
inline std::string_view ToStd(absl::string_view text) { return {text.data(), text.size()}; }
}  // namespace a3d
