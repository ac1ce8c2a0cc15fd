#pragma once
// The token of an "authorization: Bearer <token>" header, the same for gRPC metadata and
// HTTP headers.

#include <string>
#include <string_view>

#include "absl/status/statusor.h"
#include "absl/strings/ascii.h"
#include "absl/strings/match.h"

namespace a3d::server {

// Unauthenticated when the header is absent (`present` false), is not of the Bearer scheme,
// or carries an empty token. The scheme name is case-insensitive (RFC 7235).
inline absl::StatusOr<std::string> BearerToken(bool present, std::string_view header) {
  if (!present) {
    return absl::UnauthenticatedError(
        "missing authorization header (want 'authorization: Bearer <token>')");
  }
  constexpr std::string_view kScheme = "bearer ";
  if (header.size() < kScheme.size() ||
      !absl::EqualsIgnoreCase(absl::string_view(header.data(), kScheme.size()),
                              absl::string_view(kScheme.data(), kScheme.size()))) {
    return absl::UnauthenticatedError(
        "authorization header is not of the Bearer scheme (want 'Bearer <token>')");
  }
  absl::string_view token =
      absl::StripAsciiWhitespace(absl::string_view(header.data() + kScheme.size(),
                                                   header.size() - kScheme.size()));
  if (token.empty()) return absl::UnauthenticatedError("authorization header has an empty token");
  return std::string(token);
}

}  // namespace a3d::server
