// Ingest of an RGB-D scan: read it (ReadScan checks the lists, timestamps and file
// presence), summarise it as `a3d inspect` does, decode every image, make thumbnails.

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "absl/strings/str_cat.h"
#include "core/scan/scan_reader.h"
#include "core/scan/scan_summary.h"
#include "core/util/status.h"
#include "workers/ingest_stage.h"
#include "workers/thumbnails.h"

namespace a3d::workers {
namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

struct ImageStream {
  std::string name;  // "colour", "depth", "hd"
  const std::vector<TimedFile>* files;
  bool depth;
};

// One decoded image's shape, for "one size per stream".
struct ImageShape {
  int width = 0, height = 0, type = 0;
};

absl::StatusOr<ImageShape> DecodeImage(const fs::path& root, const TimedFile& file, bool depth) {
  const fs::path path = root / file.path;
  cv::Mat image;
  try {
    image = cv::imread(path.string(), cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    return absl::DataLossError(absl::StrCat(path.string(), ": cannot decode image: ", e.what()));
  }
  if (image.empty()) return absl::DataLossError(absl::StrCat(path.string(), ": cannot decode image"));
  if (depth && image.type() != CV_16UC1) {
    return absl::InvalidArgumentError(absl::StrCat(path.string(), ": depth image is not 16-bit single-channel (",
                                                   image.channels(), " channels, ",
                                                   image.elemSize1() * 8, "-bit)"));
  }
  return ImageShape{image.cols, image.rows, image.type()};
}

// Decodes every present image of the scan, checking each stream keeps one size and type.
absl::StatusOr<int64_t> DecodeAllImages(const RgbdScan& scan, const StageContext& context) {
  std::vector<ImageStream> streams = {{"colour", &scan.rgb, false}, {"depth", &scan.depth, true}};
  if (scan.hd) streams.push_back({"hd", &scan.hd->images, false});
  int64_t total = 0, decoded = 0, visited = 0;
  for (const ImageStream& stream : streams) total += static_cast<int64_t>(stream.files->size());
  for (const ImageStream& stream : streams) {
    std::optional<ImageShape> first;
    std::string first_path;
    for (const TimedFile& file : *stream.files) {
      ++visited;
      std::error_code error;
      if (!fs::exists(scan.root / file.path, error)) continue;  // allowed by allow_missing_images
      A3D_ASSIGN_OR_RETURN(const ImageShape shape, DecodeImage(scan.root, file, stream.depth));
      if (!first) {
        first = shape;
        first_path = file.path;
      } else if (shape.width != first->width || shape.height != first->height || shape.type != first->type) {
        return absl::InvalidArgumentError(absl::StrCat(
            (scan.root / file.path).string(), ": ", shape.width, "x", shape.height, " (type ", shape.type,
            ") differs from the first ", stream.name, " image ", first_path, " (", first->width, "x",
            first->height, ", type ", first->type, ")"));
      }
      ++decoded;
      if (visited % 16 == 0) {
        A3D_RETURN_IF_ERROR(context.progress.CheckCancelled("decoding scan images"));
        context.progress.Report(0.1 + 0.8 * static_cast<double>(visited) / static_cast<double>(total),
                                absl::StrCat("decoding scan images (", visited, " of ", total, ")"));
      }
    }
  }
  return decoded;
}

absl::StatusOr<std::vector<fs::path>> WriteScanThumbnails(const RgbdScan& scan, const StageContext& context,
                                                          const IngestOptions& options) {
  std::vector<std::string> colour;
  if (!scan.frames.empty()) {
    for (const RgbdFrame& frame : scan.frames) colour.push_back(frame.rgb_path);
  } else {
    for (const TimedFile& file : scan.rgb) colour.push_back(file.path);
  }
  std::vector<fs::path> thumbnails;
  const ThumbnailOptions thumbnail_options{.width_px = options.thumbnail_width_px};
  for (const int64_t index : EvenlySpacedIndexes(static_cast<int64_t>(colour.size()), options.thumbnails)) {
    const fs::path source = scan.root / colour[static_cast<size_t>(index)];
    std::error_code error;
    if (!fs::exists(source, error)) continue;
    const fs::path relative = fs::path("thumbnails") / absl::StrCat(absl::Dec(thumbnails.size(), absl::kZeroPad3), ".jpg");
    A3D_RETURN_IF_ERROR(WriteImageThumbnail(source, context.output_dir / relative, thumbnail_options));
    thumbnails.push_back(relative);
  }
  return thumbnails;
}

}  // namespace

absl::StatusOr<IngestIndex> IngestScan(const StageContext& context, const IngestOptions& options) {
  ScanReadOptions read_options;
  read_options.require_image_files = !options.allow_missing_images;
  A3D_ASSIGN_OR_RETURN(RgbdScan scan, ReadScan(context.input_dir, read_options));
  A3D_RETURN_IF_ERROR(context.progress.CheckCancelled("reading the scan"));
  context.progress.Report(0.05, "summarising the scan");
  A3D_ASSIGN_OR_RETURN(const ScanSummary summary, SummarizeScan(scan));
  if (summary.frame_count == 0) {
    return absl::InvalidArgumentError(absl::StrCat(context.input_dir.string(), ": no colour image has a depth image within ",
                                                   read_options.max_association_difference_ns / 1'000'000,
                                                   " ms (no RGB-D frames)"));
  }
  int64_t decoded = 0;
  if (options.decode_images) {
    A3D_ASSIGN_OR_RETURN(decoded, DecodeAllImages(scan, context));
  }
  context.progress.Report(0.9, "writing thumbnails");
  A3D_ASSIGN_OR_RETURN(std::vector<fs::path> thumbnails, WriteScanThumbnails(scan, context, options));
  IngestIndex index;
  index.summary = ScanSummaryToJson(summary);
  index.summary["root"] = ".";  // the upload's own folder; where it was unpacked means nothing
  index.summary["ingest"] = {{"images_decoded", decoded}, {"decoded_all_images", options.decode_images}};
  index.headline = absl::StrCat("scan (", ToAbsl(ScanLayoutName(scan.layout)), "): ", summary.frame_count,
                                " RGB-D frames, ", decoded, " images decoded, ", thumbnails.size(), " thumbnails",
                                summary.trajectory_source.empty()
                                    ? std::string()
                                    : absl::StrCat(", trajectory of ", summary.trajectory.count, " poses"),
                                summary.warnings.empty() ? "" : absl::StrCat(", ", summary.warnings.size(), " warnings"));
  index.thumbnails = std::move(thumbnails);
  return index;
}

}  // namespace a3d::workers
