#include "proto/rpc/transfer_retry.h"

#include <thread>

#include "absl/strings/str_cat.h"
#include "core/util/logging.h"
#include "core/util/status.h"

namespace a3d::rpc {

absl::Status RetryBudget::After(const absl::Status& error, std::string_view what) {
  if (!IsTransient(error)) return Annotate(error, what);
  return Spend(error, what);
}

absl::Status RetryBudget::Spend(const absl::Status& error, std::string_view what) {
  if (++failures_ > max_attempts_) {
    return absl::Status(error.code(), absl::StrCat(ToAbsl(what), ": gave up after ", max_attempts_,
                                                   " attempts: ", ToAbsl(std::string(error.message()))));
  }
  const std::chrono::milliseconds delay = backoff_.Next();
  A3D_LOG_WARN("{}: {} (attempt {} of {}, retrying in {} ms)", what, std::string(error.message()), failures_,
               max_attempts_, delay.count());
  // A reconnect delay, not synchronisation: the server is down or the link dropped.
  std::this_thread::sleep_for(delay);
  return absl::OkStatus();
}

}  // namespace a3d::rpc
