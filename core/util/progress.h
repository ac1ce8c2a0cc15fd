#pragma once
// Progress reporting and cooperative cancellation for long-running work. Workers wire these
// to the job lease (report progress, stop when the job is cancelled); the CLI prints them.

#include <functional>
#include <string_view>

#include "absl/status/status.h"

namespace a3d {

class Progress {
 public:
  // Called with a fraction in [0, 1] and a short description of the current stage.
  using ReportFn = std::function<void(double fraction, std::string_view stage)>;
  // Returns true when the caller wants the work to stop.
  using CancelFn = std::function<bool()>;

  Progress() = default;
  Progress(ReportFn report, CancelFn cancel)
      : report_(std::move(report)), cancel_(std::move(cancel)) {}

  void Report(double fraction, std::string_view stage) const;
  bool IsCancelled() const { return cancel_ && cancel_(); }
  // OK, or absl::CancelledError naming `stage`; long loops call this between steps.
  absl::Status CheckCancelled(std::string_view stage) const;

 private:
  ReportFn report_;
  CancelFn cancel_;
};

}  // namespace a3d
