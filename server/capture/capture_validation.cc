// ValidateCaptureOpen / ValidateCaptureMessage: the checks one message allows on its own.
#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <string>
#include <string_view>

#include "absl/strings/str_cat.h"
#include "core/capture/recording_io.h"
#include "core/util/status.h"
#include "server/capture/capture_assembler.h"
#include "server/capture/capture_layout.h"

namespace a3d::server {
namespace {

// ------------------------------------------------------------------ image headers
constexpr std::array<unsigned char, 8> kPngSignature = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};

bool HasPngSignature(std::string_view bytes) {
  if (bytes.size() < kPngSignature.size()) return false;
  for (size_t i = 0; i < kPngSignature.size(); ++i) {
    if (static_cast<unsigned char>(bytes[i]) != kPngSignature[i]) return false;
  }
  return true;
}

uint32_t BigEndian32(std::string_view bytes, size_t at) {
  uint32_t value = 0;
  for (size_t i = 0; i < 4; ++i) value = (value << 8) | static_cast<unsigned char>(bytes[at + i]);
  return value;
}

// The IHDR chunk must come first (PNG spec 5.6): length 13, "IHDR", width, height, bit
// depth, colour type, ...
struct PngHeader {
  uint32_t width = 0;
  uint32_t height = 0;
  int bit_depth = 0;
  int colour_type = 0;
};

absl::StatusOr<PngHeader> ReadPngHeader(std::string_view bytes, std::string_view what) {
  if (!HasPngSignature(bytes)) {
    return absl::InvalidArgumentError(absl::StrCat(ToAbsl(what), " is not a PNG (no PNG signature)"));
  }
  if (bytes.size() < 33 || BigEndian32(bytes, 8) != 13 || bytes.substr(12, 4) != "IHDR") {
    return absl::InvalidArgumentError(absl::StrCat(ToAbsl(what), " is a truncated PNG (no IHDR chunk)"));
  }
  PngHeader header{BigEndian32(bytes, 16), BigEndian32(bytes, 20),
                   static_cast<unsigned char>(bytes[24]), static_cast<unsigned char>(bytes[25])};
  if (header.width == 0 || header.height == 0) {
    return absl::InvalidArgumentError(absl::StrCat(ToAbsl(what), " has size ", header.width, "x",
                                                   header.height));
  }
  return header;
}

absl::Status CheckDepthPng(std::string_view bytes) {
  A3D_ASSIGN_OR_RETURN(const PngHeader header, ReadPngHeader(bytes, "depth image"));
  if (header.bit_depth != 16 || header.colour_type != 0) {
    return absl::InvalidArgumentError(absl::StrCat(
        "depth image must be a 16-bit greyscale PNG (lossless depth units), found bit depth ",
        header.bit_depth, ", colour type ", header.colour_type));
  }
  return absl::OkStatus();
}

absl::Status CheckColourImage(std::string_view bytes, const std::string& encoding, std::string_view what) {
  if (encoding == "png") return ReadPngHeader(bytes, what).status();
  if (encoding == "jpeg") {
    if (bytes.size() < 4 || static_cast<unsigned char>(bytes[0]) != 0xff ||
        static_cast<unsigned char>(bytes[1]) != 0xd8 || static_cast<unsigned char>(bytes[2]) != 0xff) {
      return absl::InvalidArgumentError(
          absl::StrCat(ToAbsl(what), " has color_encoding 'jpeg' but is not a JPEG (no FF D8 FF start)"));
    }
    return absl::OkStatus();
  }
  return absl::InvalidArgumentError(absl::StrCat(ToAbsl(what), ": color_encoding '", encoding,
                                                 "' is not one of 'png', 'jpeg'"));
}

// ------------------------------------------------------------------ paths
absl::Status CheckSafeRelativePath(const std::string& path, std::string_view what,
                                   const CaptureLimits& limits) {
  auto refuse = [&](std::string_view why) {
    return absl::InvalidArgumentError(absl::StrCat(ToAbsl(what), " '", path, "' ", ToAbsl(why)));
  };
  if (path.empty()) return absl::InvalidArgumentError(absl::StrCat(ToAbsl(what), " is empty"));
  if (static_cast<int>(path.size()) > limits.max_path_chars) {
    return refuse(absl::StrCat("is longer than ", limits.max_path_chars, " characters"));
  }
  if (path.front() == '/') return refuse("is absolute (must be relative to the capture folder)");
  for (char c : path) {
    const bool allowed = std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' ||
                         c == '-' || c == '/';
    if (!allowed) return refuse("may only contain letters, digits, '.', '_', '-' and '/'");
  }
  size_t begin = 0;
  while (begin <= path.size()) {
    const size_t end = std::min(path.find('/', begin), path.size());
    const std::string_view component = std::string_view(path).substr(begin, end - begin);
    if (component.empty()) return refuse("has an empty path component ('//' or a trailing '/')");
    if (component == "." || component == "..") return refuse("has a '.' or '..' component");
    begin = end + 1;
  }
  return absl::OkStatus();
}

absl::Status CheckFile(pb::CaptureKind kind, const pb::CaptureFile& file, const CaptureLimits& limits) {
  A3D_RETURN_IF_ERROR(CheckSafeRelativePath(file.path(), "file path", limits));
  if (IsGeneratedPath(kind, file.path())) {
    return absl::InvalidArgumentError(absl::StrCat(
        "file path '", file.path(), "' is written by the server from the streamed data (",
        ToAbsl(GeneratedPathsDescription(kind)), "); it cannot be sent as a file"));
  }
  return absl::OkStatus();
}

// ------------------------------------------------------------------ payloads
absl::Status CheckTimestamp(int64_t timestamp_ns, std::string_view what) {
  if (timestamp_ns < 0) {
    return absl::InvalidArgumentError(absl::StrCat(ToAbsl(what), " ", timestamp_ns, " is negative"));
  }
  return absl::OkStatus();
}

absl::Status CheckRgbd(const pb::RgbdFrame& frame) {
  if (frame.hd()) {
    if (frame.color().empty()) return absl::InvalidArgumentError("HD frame has no colour image");
    if (!frame.depth_png16().empty() || frame.depth_timestamp_ns() != 0) {
      return absl::InvalidArgumentError("HD frame carries depth (HD frames are colour only)");
    }
  } else if (frame.color().empty() && frame.depth_png16().empty()) {
    return absl::InvalidArgumentError("RGB-D frame has neither a colour nor a depth image");
  }
  if (!frame.color().empty()) {
    A3D_RETURN_IF_ERROR(CheckTimestamp(frame.color_timestamp_ns(), "color_timestamp_ns"));
    A3D_RETURN_IF_ERROR(CheckColourImage(frame.color(), frame.color_encoding(),
                                         frame.hd() ? "HD colour image" : "colour image"));
  }
  if (!frame.depth_png16().empty()) {
    A3D_RETURN_IF_ERROR(CheckTimestamp(frame.depth_timestamp_ns(), "depth_timestamp_ns"));
    A3D_RETURN_IF_ERROR(CheckDepthPng(frame.depth_png16()));
  }
  return absl::OkStatus();
}

absl::Status CheckEye(const pb::EyeData& eye, std::string_view where) {
  const bool finite = (!eye.has_gaze_px() || (std::isfinite(eye.x_px()) && std::isfinite(eye.y_px()))) &&
                      (!eye.has_origin() || (std::isfinite(eye.origin_x_mm()) &&
                                             std::isfinite(eye.origin_y_mm()) &&
                                             std::isfinite(eye.origin_z_mm()))) &&
                      (!eye.has_direction() ||
                       (std::isfinite(eye.dir_x()) && std::isfinite(eye.dir_y()) && std::isfinite(eye.dir_z())));
  if (!finite) {
    return absl::InvalidArgumentError(
        absl::StrCat(ToAbsl(where), ": a gaze point, origin or direction marked present is not finite"));
  }
  return absl::OkStatus();
}

absl::Status CheckGaze(const pb::GazeBatch& batch) {
  if (batch.samples().empty()) return absl::InvalidArgumentError("gaze batch has no samples");
  for (int i = 0; i < batch.samples_size(); ++i) {
    const pb::GazeSample& sample = batch.samples(i);
    const std::string where = absl::StrCat("gaze sample ", i, " (timestamp_ns ", sample.timestamp_ns(), ")");
    A3D_RETURN_IF_ERROR(CheckTimestamp(sample.timestamp_ns(), absl::StrCat("gaze sample ", i, " timestamp_ns")));
    if (i > 0 && sample.timestamp_ns() < batch.samples(i - 1).timestamp_ns()) {
      return absl::InvalidArgumentError(absl::StrCat(where, " is earlier than sample ", i - 1, " (",
                                                     batch.samples(i - 1).timestamp_ns(), ")"));
    }
    if (sample.valid() && !(std::isfinite(sample.x_px()) && std::isfinite(sample.y_px()))) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": valid but x_px/y_px not finite"));
    }
    if (sample.has_left()) A3D_RETURN_IF_ERROR(CheckEye(sample.left(), absl::StrCat(where, " left eye")));
    if (sample.has_right()) A3D_RETURN_IF_ERROR(CheckEye(sample.right(), absl::StrCat(where, " right eye")));
  }
  return absl::OkStatus();
}

absl::Status CheckVideo(const pb::VideoChunk& chunk, const CaptureLimits& limits) {
  A3D_RETURN_IF_ERROR(CheckSafeRelativePath(chunk.file_name(), "video file_name", limits));
  if (chunk.file_name().find('/') != std::string::npos) {
    return absl::InvalidArgumentError(absl::StrCat("video file_name '", chunk.file_name(),
                                                   "' must be a plain file name (no '/')"));
  }
  if (IsGeneratedPath(pb::CAPTURE_KIND_RECORDING, chunk.file_name()) ||
      chunk.file_name() == kRecordingMetadataFileName) {
    return absl::InvalidArgumentError(absl::StrCat("video file_name '", chunk.file_name(),
                                                   "' is the name of a recording file"));
  }
  if (chunk.offset() < 0) return absl::InvalidArgumentError(absl::StrCat("video chunk offset ", chunk.offset(), " is negative"));
  if (chunk.data().empty()) return absl::InvalidArgumentError("video chunk has no data");
  return absl::OkStatus();
}

absl::Status CheckSceneFrames(const pb::SceneFrames& frames) {
  if (frames.timestamps_ns().empty()) return absl::InvalidArgumentError("scene frames message has no timestamps");
  for (int i = 0; i < frames.timestamps_ns_size(); ++i) {
    A3D_RETURN_IF_ERROR(CheckTimestamp(frames.timestamps_ns(i), absl::StrCat("scene frame ", i, " timestamp_ns")));
    if (i > 0 && frames.timestamps_ns(i) <= frames.timestamps_ns(i - 1)) {
      return absl::InvalidArgumentError(absl::StrCat("scene frame ", i, " timestamp_ns ", frames.timestamps_ns(i),
                                                     " is not after frame ", i - 1, " (",
                                                     frames.timestamps_ns(i - 1), ")"));
    }
  }
  return absl::OkStatus();
}

// Which payloads a session of `kind` may carry.
absl::Status CheckPayloadKind(pb::CaptureKind kind, pb::CaptureRequest::PayloadCase payload) {
  using P = pb::CaptureRequest::PayloadCase;
  const bool scan_payload = payload == P::kRgbd;
  const bool recording_payload = payload == P::kGaze || payload == P::kVideo || payload == P::kSceneFrames;
  if (payload == P::kFile || (kind == pb::CAPTURE_KIND_SCAN && scan_payload) ||
      (kind == pb::CAPTURE_KIND_RECORDING && recording_payload)) {
    return absl::OkStatus();
  }
  return absl::InvalidArgumentError(absl::StrCat("a ", ToAbsl(PayloadName(payload)),
                                                 " message does not belong in a ",
                                                 ToAbsl(CaptureKindName(kind)), " capture"));
}

absl::Status CheckPayload(pb::CaptureKind kind, const pb::CaptureRequest& request,
                          const CaptureLimits& limits) {
  switch (request.payload_case()) {
    case pb::CaptureRequest::kFile: return CheckFile(kind, request.file(), limits);
    case pb::CaptureRequest::kRgbd: return CheckRgbd(request.rgbd());
    case pb::CaptureRequest::kGaze: return CheckGaze(request.gaze());
    case pb::CaptureRequest::kVideo: return CheckVideo(request.video(), limits);
    case pb::CaptureRequest::kSceneFrames: return CheckSceneFrames(request.scene_frames());
    default: return absl::InternalError("unreachable: payload kind checked before");
  }
}

}  // namespace

absl::Status ValidateCaptureOpen(const pb::CaptureOpen& open) {
  if (open.kind() != pb::CAPTURE_KIND_SCAN && open.kind() != pb::CAPTURE_KIND_RECORDING) {
    return absl::InvalidArgumentError(absl::StrCat("capture open: kind ", static_cast<int>(open.kind()),
                                                   " is not SCAN or RECORDING"));
  }
  return absl::OkStatus();
}

absl::Status ValidateCaptureMessage(const pb::CaptureOpen& open, const pb::CaptureRequest& request,
                                    const CaptureLimits& limits) {
  A3D_RETURN_IF_ERROR(ValidateCaptureOpen(open));
  const std::string where =
      absl::StrCat("capture message seq ", request.seq(), " (", ToAbsl(PayloadName(request.payload_case())), ")");
  const pb::CaptureRequest::PayloadCase payload = request.payload_case();
  if (payload == pb::CaptureRequest::PAYLOAD_NOT_SET) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": no payload set"));
  }
  if (payload == pb::CaptureRequest::kOpen || payload == pb::CaptureRequest::kFinish) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": not a data message"));
  }
  if (request.seq() < 1) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": data messages are numbered from 1"));
  }
  const int64_t size_bytes = static_cast<int64_t>(request.ByteSizeLong());
  if (size_bytes > limits.max_message_bytes) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": ", size_bytes, " bytes, over the limit of ",
                                                   limits.max_message_bytes, " bytes per message"));
  }
  A3D_RETURN_IF_ERROR(Annotate(CheckPayloadKind(open.kind(), payload), where));
  return Annotate(CheckPayload(open.kind(), request, limits), where);
}

}  // namespace a3d::server
