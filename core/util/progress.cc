#include "core/util/progress.h"

#include <algorithm>

#include "absl/strings/str_cat.h"

namespace a3d {

void Progress::Report(double fraction, std::string_view stage) const {
  if (report_) report_(std::clamp(fraction, 0.0, 1.0), stage);
}

absl::Status Progress::CheckCancelled(std::string_view stage) const {
  if (IsCancelled()) return absl::CancelledError(absl::StrCat("cancelled during ", absl::string_view(stage.data(), stage.size())));
  return absl::OkStatus();
}

}  // namespace a3d
