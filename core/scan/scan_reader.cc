#include "core/scan/scan_reader.h"

#include "absl/strings/str_cat.h"
#include "core/scan/image_folders.h"
#include "core/scan/tum_format.h"
#include "core/util/status.h"

namespace a3d {
namespace fs = std::filesystem;
namespace {

ImageFileCount CountPresent(const fs::path& root, const std::vector<TimedFile>& files) {
  ImageFileCount count;
  count.listed = static_cast<int64_t>(files.size());
  for (const TimedFile& file : files) {
    std::error_code error;  // an unreadable path counts as missing rather than failing
    if (fs::is_regular_file(root / file.path, error)) {
      ++count.present;
    } else if (count.first_missing.empty()) {
      count.first_missing = file.path;
    }
  }
  return count;
}

absl::Status RequirePresent(const fs::path& root, std::string_view what,
                            const ImageFileCount& count) {
  if (count.present == count.listed) return absl::OkStatus();
  return absl::NotFoundError(
      absl::StrCat(root.string(), ": ", count.listed - count.present, " of ", count.listed,
                   " listed ", ToAbsl(what), " files are missing (first: ", count.first_missing,
                   "); set ScanReadOptions::require_image_files = false to read the lists anyway"));
}

}  // namespace

absl::Status ScanReadOptions::Validate() const {
  if (max_association_difference_ns < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("max_association_difference_ns is negative: ", max_association_difference_ns));
  }
  return absl::OkStatus();
}

absl::StatusOr<ScanLayout> DetectScanLayout(const fs::path& dir) {
  if (!fs::is_directory(dir)) {
    return absl::NotFoundError(absl::StrCat(dir.string(), ": no such directory"));
  }
  // Either TUM list makes it TUM, so a missing partner is reported as missing rather than
  // as "unknown layout".
  if (fs::exists(dir / kTumRgbListName) || fs::exists(dir / kTumDepthListName)) {
    return ScanLayout::kTum;
  }
  if (FindImageFolderColourDir(dir)) return ScanLayout::kImageFolders;
  return absl::NotFoundError(absl::StrCat(
      dir.string(), ": not a scan folder: looked for rgb.txt + depth.txt (TUM layout) and for ",
      "depth/ plus one of image/, color/, rgb/ (image folders)"));
}

ImageFileCheck CheckImageFiles(const RgbdScan& scan) {
  ImageFileCheck check;
  check.checked = true;
  check.rgb = CountPresent(scan.root, scan.rgb);
  check.depth = CountPresent(scan.root, scan.depth);
  if (scan.hd) check.hd = CountPresent(scan.root, scan.hd->images);
  return check;
}

absl::StatusOr<RgbdScan> ReadScan(const fs::path& dir, const ScanReadOptions& options) {
  A3D_RETURN_IF_ERROR(options.Validate());
  A3D_ASSIGN_OR_RETURN(const ScanLayout layout, DetectScanLayout(dir));
  absl::StatusOr<RgbdScan> scan =
      layout == ScanLayout::kTum ? ReadTumScan(dir, options) : ReadImageFolderScan(dir, options);
  if (!scan.ok() || !options.check_image_files) return scan;
  scan->image_files = CheckImageFiles(*scan);
  if (options.require_image_files) {
    A3D_RETURN_IF_ERROR(RequirePresent(dir, "colour", scan->image_files.rgb));
    A3D_RETURN_IF_ERROR(RequirePresent(dir, "depth", scan->image_files.depth));
    A3D_RETURN_IF_ERROR(RequirePresent(dir, "HD colour", scan->image_files.hd));
  }
  return scan;
}

}  // namespace a3d
