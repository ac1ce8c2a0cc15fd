#include "workers/scan_frames.h"

#include "absl/strings/str_cat.h"
#include "core/gaze/gaze_mapping.h"
#include "core/util/status.h"

namespace a3d::workers {

namespace {

FrameSource HdSource(const RgbdScan& scan) {
  return FrameSource{"hd_rgb", scan.hd->image_list, scan.hd->camera, scan.hd->rgb_from_hd, scan.hd->images};
}

FrameSource RgbSource(const RgbdScan& scan) {
  return FrameSource{"rgb", std::string(kTumRgbListName), scan.camera, Rigid3d::Identity(), scan.rgb};
}

}  // namespace

FrameSource FrameSourceOf(const RgbdScan& scan) {
  return scan.hd && !scan.hd->images.empty() ? HdSource(scan) : RgbSource(scan);
}

absl::StatusOr<FrameSource> ReadFrameSource(const std::filesystem::path& scan_dir, const std::string& source,
                                            const std::string& stage) {
  ScanReadOptions options;
  options.check_image_files = false;  // only the lists and camera.json are needed
  absl::StatusOr<RgbdScan> scan = ReadScan(scan_dir, options);
  if (!scan.ok()) return Annotate(scan.status(), absl::StrCat(stage, " reads the scan's camera.json and frame lists"));
  const bool hd = source == "hd_rgb" || (source == "auto" && scan->hd.has_value());
  if (hd && !scan->hd) {
    return absl::FailedPreconditionError(
        "parameter source=hd_rgb, but the scan has no HD stream (camera.json hd_camera + hd_rgb.txt)");
  }
  return hd ? HdSource(*scan) : RgbSource(*scan);
}

std::optional<Rigid3d> WorldFromFrame(const FrameSource& source, const std::vector<TimedPose>& trajectory, size_t index,
                                      int64_t max_pose_gap_ns) {
  const std::optional<Rigid3d> world_from_rgb =
      gaze::InterpolatePose(trajectory, source.frames[index].timestamp_ns, max_pose_gap_ns);
  if (!world_from_rgb) return std::nullopt;
  return *world_from_rgb * source.rgb_from_frame;
}

}  // namespace a3d::workers
