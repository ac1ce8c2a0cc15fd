#pragma once
// Internal to blob_transfer.cc and file_tree.cc: how transfers retry after transient
// failures (a dropped connection, a restarting server).

#include <chrono>
#include <string_view>

#include "absl/status/status.h"
#include "proto/rpc/channel.h"

namespace a3d::rpc {

// Deadline of the small unary calls of a transfer (CreateUpload, GetUpload); streams have
// none, since their length depends on the file size and the link.
inline constexpr std::chrono::milliseconds kUnaryCallTimeout{30'000};

// Counts failures in a row that made no progress; a transfer gives up after max_attempts.
class RetryBudget {
 public:
  explicit RetryBudget(int max_attempts) : max_attempts_(max_attempts) {}

  // For a transient `error`: logs it, waits the backoff delay and returns OK (try again),
  // unless the budget is spent. Anything else comes back annotated with `what`.
  absl::Status After(const absl::Status& error, std::string_view what);
  // As After, for an error the caller has decided is worth retrying whatever its code.
  absl::Status Spend(const absl::Status& error, std::string_view what);
  // Progress was made: the next failure starts a fresh count and a short delay.
  void Reset() {
    failures_ = 0;
    backoff_.Reset();
  }

 private:
  int max_attempts_;
  int failures_ = 0;
  Backoff backoff_;
};

}  // namespace a3d::rpc
