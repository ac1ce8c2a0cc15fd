#include "client/capture/openni_source.h"

#include <dlfcn.h>

#include <algorithm>
#include <cmath>
#include <deque>
#include <fstream>
#include <mutex>
#include <thread>

#include <openni2/OpenNI.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "core/scan/camera_json.h"
#include "core/util/logging.h"
#include "core/util/status.h"

namespace a3d::client {
namespace fs = std::filesystem;
namespace {

// ------------------------------------------------------------------ OpenNI2 runtime
absl::Status InitializeOpenNi() {
  static std::once_flag once;
  static absl::Status status;
  std::call_once(once, [] {
    if (openni::OpenNI::initialize() != openni::STATUS_OK) {
      status = absl::UnavailableError(absl::StrCat("OpenNI2 failed to initialise: ",
                                                   openni::OpenNI::getExtendedError(), " (",
                                                   DescribeOpenNiDrivers(), ")"));
    }
  });
  return status;
}

std::string ExtendedError() {
  std::string text = openni::OpenNI::getExtendedError();
  text.erase(std::remove_if(text.begin(), text.end(), [](char c) { return c == '\n' || c == '\t'; }), text.end());
  return text.empty() ? "no detail" : text;
}

// Repository= from OpenNI.ini (OpenNI2's own default: OpenNI2/Drivers, relative to the
// folder of libOpenNI2.so).
std::string ConfiguredRepository(const fs::path& ini) {
  std::ifstream in(ini);
  std::string line, repository = "OpenNI2/Drivers";
  while (std::getline(in, line)) {
    if (line.rfind("Repository=", 0) == 0) repository = line.substr(std::string("Repository=").size());
  }
  return repository;
}

// ------------------------------------------------------------------ frames
struct EncodedFrame {
  bool colour = false;
  int64_t timestamp_ns = 0;
  std::string bytes;
};

absl::StatusOr<std::string> Encode(const cv::Mat& image, const std::string& extension, const std::vector<int>& params) {
  std::vector<uchar> buffer;
  try {
    if (!cv::imencode(extension, image, buffer, params)) {
      return absl::InternalError(absl::StrCat("OpenCV could not encode a frame as ", extension));
    }
  } catch (const cv::Exception& error) {
    return absl::InternalError(absl::StrCat("OpenCV encoding ", extension, ": ", error.what()));
  }
  return std::string(buffer.begin(), buffer.end());
}

// The stream's mode closest to 640x480 at 30 Hz in `format` (live devices offer many).
std::optional<openni::VideoMode> PickMode(const openni::SensorInfo& info, openni::PixelFormat format) {
  std::optional<openni::VideoMode> best;
  int best_cost = 0;
  const openni::Array<openni::VideoMode>& modes = info.getSupportedVideoModes();
  for (int i = 0; i < modes.getSize(); ++i) {
    if (modes[i].getPixelFormat() != format) continue;
    const int cost = std::abs(modes[i].getResolutionX() - 640) + std::abs(modes[i].getResolutionY() - 480) +
                     10 * std::abs(modes[i].getFps() - 30);
    if (!best || cost < best_cost) {
      best = modes[i];
      best_cost = cost;
    }
  }
  return best;
}

class OpenNiSource : public CaptureSource {
 public:
  explicit OpenNiSource(OpenNiSourceOptions options) : options_(std::move(options)) {}
  ~OpenNiSource() override {
    depth_.stop();
    colour_.stop();
    // OpenNI2's DummyDevice driver only flags its frame thread to stop and does not join
    // it; destroying the stream at once lets that thread touch freed memory. One frame
    // period and a margin is enough for it to see the flag.
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    depth_.destroy();
    colour_.destroy();
    device_.close();
  }

  absl::Status Open() {
    A3D_RETURN_IF_ERROR(OpenDevice());
    A3D_RETURN_IF_ERROR(CreateStream(openni::SENSOR_DEPTH, "depth", &depth_));
    A3D_RETURN_IF_ERROR(CreateStream(openni::SENSOR_COLOR, "colour", &colour_));
    if (!device_.isFile()) ChooseModes();
    if (device_.isImageRegistrationModeSupported(openni::IMAGE_REGISTRATION_DEPTH_TO_COLOR)) {
      registered_ = device_.setImageRegistrationMode(openni::IMAGE_REGISTRATION_DEPTH_TO_COLOR) == openni::STATUS_OK;
    }
    device_.setDepthColorSyncEnabled(true);  // best effort: pairs frames more closely
    if (openni::PlaybackControl* playback = device_.getPlaybackControl()) {
      playback->setRepeatEnabled(false);
      depth_frames_in_file_ = playback->getNumberOfFrames(depth_);
      colour_frames_in_file_ = playback->getNumberOfFrames(colour_);
    }
    A3D_RETURN_IF_ERROR(CheckModes());
    if (depth_.start() != openni::STATUS_OK) return StreamError("start the depth stream");
    if (colour_.start() != openni::STATUS_OK) return StreamError("start the colour stream");
    return absl::OkStatus();
  }

  pb::CaptureKind kind() const override { return pb::CAPTURE_KIND_SCAN; }
  std::string device() const override { return device_name_; }

  absl::StatusOr<std::optional<SourceMessage>> Next() override {
    while (out_.empty() && !ended_) A3D_RETURN_IF_ERROR(ReadFrame());
    if (out_.empty()) return std::optional<SourceMessage>();
    SourceMessage message = std::move(out_.front());
    out_.pop_front();
    return std::optional<SourceMessage>(std::move(message));
  }

 private:
  absl::Status OpenDevice() {
    std::string uri = options_.device_uri;
    if (!options_.oni_file.empty()) {
      if (!fs::is_regular_file(options_.oni_file)) {
        return absl::NotFoundError(absl::StrCat(options_.oni_file.string(), ": no such .oni file"));
      }
      uri = options_.oni_file.string();
    }
    A3D_RETURN_IF_ERROR(InitializeOpenNi());
    if (uri.empty()) {
      A3D_ASSIGN_OR_RETURN(std::vector<OpenNiDeviceInfo> devices, ListOpenNiDevices());
      if (devices.empty()) {
        return absl::NotFoundError(absl::StrCat(
            "no OpenNI2 device found: OpenNI2's device list is empty. It loads its drivers from the ",
            DescribeOpenNiDrivers(), ". An ASUS Xtion or PrimeSense Carmine needs libPS1080.so and USB access "
            "(is it plugged in? `lsusb` lists vendor 1d27; the udev rules of libopenni2-0 grant access); a Kinect "
            "v1 needs libfreenect's OpenNI2 driver (libFreenectDriver.so) in that folder. To replay a recording, "
            "use --oni FILE"));
      }
      uri = devices.front().uri;
    }
    if (device_.open(uri.c_str()) != openni::STATUS_OK) {
      return absl::NotFoundError(absl::StrCat("OpenNI2 could not open device '", uri, "': ", ExtendedError(),
                                              " (", DescribeOpenNiDrivers(), ")"));
    }
    const openni::DeviceInfo& info = device_.getDeviceInfo();
    device_name_ = device_.isFile()
                       ? absl::StrCat("OpenNI2 playback of ", uri)
                       : absl::StrCat(info.getVendor(), " ", info.getName(), " (OpenNI2, ", uri, ")");
    return absl::OkStatus();
  }

  absl::Status CreateStream(openni::SensorType type, std::string_view name, openni::VideoStream* stream) {
    if (device_.getSensorInfo(type) == nullptr) {
      return absl::NotFoundError(absl::StrCat(device_name_, " has no ", ToAbsl(name), " sensor; a scan needs depth and colour"));
    }
    if (stream->create(device_, type) != openni::STATUS_OK) return StreamError(absl::StrCat("create the ", ToAbsl(name), " stream"));
    return absl::OkStatus();
  }

  // Best effort: a device that refuses a mode it lists (OpenNI2's Dummy device does) keeps
  // its current one, which CheckModes then judges.
  void ChooseModes() {
    const std::optional<openni::VideoMode> depth = PickMode(*device_.getSensorInfo(openni::SENSOR_DEPTH), openni::PIXEL_FORMAT_DEPTH_1_MM);
    const std::optional<openni::VideoMode> colour = PickMode(*device_.getSensorInfo(openni::SENSOR_COLOR), openni::PIXEL_FORMAT_RGB888);
    if (depth && depth_.setVideoMode(*depth) != openni::STATUS_OK) {
      A3D_LOG_WARN("{}: could not set depth mode {}x{}: {}; keeping the current one", device_name_,
                   depth->getResolutionX(), depth->getResolutionY(), ExtendedError());
    }
    if (colour && colour_.setVideoMode(*colour) != openni::STATUS_OK) {
      A3D_LOG_WARN("{}: could not set colour mode {}x{}: {}; keeping the current one", device_name_,
                   colour->getResolutionX(), colour->getResolutionY(), ExtendedError());
    }
  }

  absl::Status CheckModes() {
    const openni::VideoMode depth = depth_.getVideoMode();
    const openni::VideoMode colour = colour_.getVideoMode();
    if (depth.getPixelFormat() == openni::PIXEL_FORMAT_DEPTH_1_MM) {
      depth_scale_ = 1000.0;
    } else if (depth.getPixelFormat() == openni::PIXEL_FORMAT_DEPTH_100_UM) {
      depth_scale_ = 10000.0;
    } else {
      return absl::InvalidArgumentError(absl::StrCat(device_name_, ": depth pixel format ", depth.getPixelFormat(),
                                                     " is not 1 mm or 100 um depth"));
    }
    if (colour.getPixelFormat() != openni::PIXEL_FORMAT_RGB888) {
      return absl::InvalidArgumentError(absl::StrCat(device_name_, ": colour pixel format ", colour.getPixelFormat(),
                                                     " is not RGB888"));
    }
    if (depth.getResolutionX() != colour.getResolutionX() || depth.getResolutionY() != colour.getResolutionY()) {
      return absl::InvalidArgumentError(absl::StrCat(device_name_, ": depth ", depth.getResolutionX(), "x",
                                                     depth.getResolutionY(), " and colour ", colour.getResolutionX(),
                                                     "x", colour.getResolutionY(),
                                                     " differ; one camera.json cannot describe both"));
    }
    return absl::OkStatus();
  }

  absl::Status StreamError(std::string_view what) const {
    return absl::InternalError(absl::StrCat(device_name_, ": OpenNI2 could not ", ToAbsl(what), ": ", ExtendedError()));
  }

  // camera.json from the colour stream's field of view; OpenNI2's Dummy device and some
  // files report none, and then the Kinect default (scaled) is all there is.
  std::string CameraJson() const {
    const openni::VideoMode mode = colour_.getVideoMode();
    const int width = mode.getResolutionX(), height = mode.getResolutionY();
    const double hfov = colour_.getHorizontalFieldOfView(), vfov = colour_.getVerticalFieldOfView();
    Camera camera = KinectDefaultCamera().Scaled(width, height);
    if (hfov > 0.1 && vfov > 0.1 && hfov < 3.0 && vfov < 3.0) {
      camera = Camera::Pinhole(width, height, 0.5 * width / std::tan(0.5 * hfov), 0.5 * height / std::tan(0.5 * vfov),
                               0.5 * (width - 1), 0.5 * (height - 1));
    } else {
      A3D_LOG_WARN("{}: no field of view reported; camera.json gets the Kinect default intrinsics scaled to {}x{}",
                   device_name_, width, height);
    }
    if (!registered_) {
      A3D_LOG_WARN("{}: depth is not registered to colour; the frames are stored as they come", device_name_);
    }
    return FormatCameraJson(ScanCameraConfig{camera, depth_scale_, std::nullopt});
  }

  bool AtEndOfFile() const {
    return device_.isFile() && depth_read_ >= depth_frames_in_file_ && colour_read_ >= colour_frames_in_file_;
  }

  bool LimitReached(int64_t timestamp_ns) const {
    if (options_.max_frames > 0 && colour_read_ >= options_.max_frames) return true;
    return options_.max_duration_s > 0 && first_ns_ &&
           static_cast<double>(timestamp_ns - *first_ns_) * 1e-9 >= options_.max_duration_s;
  }

  // Waits for the next frame of either stream (in short slices, so a stop request is seen),
  // encodes it and queues messages.
  absl::Status ReadFrame() {
    if ((options_.should_stop && options_.should_stop()) || AtEndOfFile()) return End();
    openni::VideoStream* streams[] = {&depth_, &colour_};
    int ready = -1;
    const auto give_up = std::chrono::steady_clock::now() + options_.frame_timeout;
    while (openni::OpenNI::waitForAnyStream(streams, 2, &ready, 200) != openni::STATUS_OK) {
      if (options_.should_stop && options_.should_stop()) return End();
      if (std::chrono::steady_clock::now() >= give_up) {
        if (device_.isFile() && (depth_read_ > 0 || colour_read_ > 0)) return End();  // the file ran out
        return absl::DeadlineExceededError(absl::StrCat(device_name_, ": no frame for ", options_.frame_timeout.count(),
                                                        " ms (read ", depth_read_, " depth and ", colour_read_,
                                                        " colour frames so far)"));
      }
    }
    openni::VideoFrameRef frame;
    if (streams[ready]->readFrame(&frame) != openni::STATUS_OK) return StreamError("read a frame");
    A3D_ASSIGN_OR_RETURN(EncodedFrame encoded, EncodeFrame(frame, ready == 1));
    if (!first_ns_) {
      first_ns_ = encoded.timestamp_ns;
      pb::CaptureRequest request;
      request.mutable_file()->set_path(std::string(kCameraJsonName));
      request.mutable_file()->set_data(CameraJson());
      out_.push_back({encoded.timestamp_ns, std::move(request)});
    }
    if (LimitReached(encoded.timestamp_ns)) return End();
    (encoded.colour ? colour_read_ : depth_read_) += 1;
    Pair(std::move(encoded));
    return absl::OkStatus();
  }

  absl::StatusOr<EncodedFrame> EncodeFrame(const openni::VideoFrameRef& frame, bool colour) const {
    const int width = frame.getWidth(), height = frame.getHeight();
    EncodedFrame encoded;
    encoded.colour = colour;
    encoded.timestamp_ns = static_cast<int64_t>(frame.getTimestamp()) * 1000;  // OpenNI2: microseconds
    const int bytes_per_pixel = colour ? 3 : 2;
    if (width <= 0 || height <= 0 || frame.getDataSize() < width * height * bytes_per_pixel) {
      return absl::DataLossError(absl::StrCat(device_name_, ": ", colour ? "colour" : "depth", " frame ",
                                              frame.getFrameIndex(), " has ", frame.getDataSize(), " bytes for ",
                                              width, "x", height));
    }
    void* data = const_cast<void*>(frame.getData());
    const int stride = frame.getStrideInBytes() > 0 ? frame.getStrideInBytes() : width * bytes_per_pixel;
    if (!colour) {
      A3D_ASSIGN_OR_RETURN(encoded.bytes, Encode(cv::Mat(height, width, CV_16UC1, data, stride), ".png", {}));
      return encoded;
    }
    cv::Mat bgr;
    cv::cvtColor(cv::Mat(height, width, CV_8UC3, data, stride), bgr, cv::COLOR_RGB2BGR);
    if (options_.colour_encoding == ColourEncoding::kPng) {
      A3D_ASSIGN_OR_RETURN(encoded.bytes, Encode(bgr, ".png", {}));
    } else {
      A3D_ASSIGN_OR_RETURN(encoded.bytes, Encode(bgr, ".jpg", {cv::IMWRITE_JPEG_QUALITY, options_.jpeg_quality}));
    }
    return encoded;
  }

  // A colour and a depth frame travel together; a second frame of the same kind before its
  // partner arrives sends the waiting one alone.
  void Pair(EncodedFrame frame) {
    std::optional<EncodedFrame>& same = frame.colour ? pending_colour_ : pending_depth_;
    if (same) Emit(std::move(*same), std::nullopt);
    same.reset();
    std::optional<EncodedFrame>& other = frame.colour ? pending_depth_ : pending_colour_;
    if (!other) {
      same = std::move(frame);
      return;
    }
    EncodedFrame partner = std::move(*other);
    other.reset();
    Emit(std::move(frame), std::move(partner));
  }

  void Emit(EncodedFrame a, std::optional<EncodedFrame> b) {
    SourceMessage message;
    message.timestamp_ns = b ? std::max(a.timestamp_ns, b->timestamp_ns) : a.timestamp_ns;
    pb::RgbdFrame* rgbd = message.request.mutable_rgbd();
    for (EncodedFrame* frame : {&a, b ? &*b : nullptr}) {
      if (frame == nullptr) continue;
      if (frame->colour) {
        rgbd->set_color_timestamp_ns(frame->timestamp_ns);
        rgbd->set_color_encoding(options_.colour_encoding == ColourEncoding::kPng ? "png" : "jpeg");
        rgbd->set_color(std::move(frame->bytes));
      } else {
        rgbd->set_depth_timestamp_ns(frame->timestamp_ns);
        rgbd->set_depth_png16(std::move(frame->bytes));
      }
    }
    out_.push_back(std::move(message));
  }

  absl::Status End() {
    if (pending_colour_) Emit(std::move(*pending_colour_), std::nullopt);
    if (pending_depth_) Emit(std::move(*pending_depth_), std::nullopt);
    pending_colour_.reset();
    pending_depth_.reset();
    ended_ = true;
    return absl::OkStatus();
  }

  const OpenNiSourceOptions options_;
  openni::Device device_;
  openni::VideoStream depth_, colour_;
  std::string device_name_;
  bool registered_ = false;
  double depth_scale_ = 1000.0;
  int depth_frames_in_file_ = 0, colour_frames_in_file_ = 0;
  int64_t depth_read_ = 0, colour_read_ = 0;
  std::optional<int64_t> first_ns_;
  std::optional<EncodedFrame> pending_colour_, pending_depth_;
  std::deque<SourceMessage> out_;
  bool ended_ = false;
};

}  // namespace

absl::Status OpenNiSourceOptions::Validate() const {
  if (!device_uri.empty() && !oni_file.empty()) {
    return absl::InvalidArgumentError("give a device URI or an .oni file, not both");
  }
  if (jpeg_quality < 1 || jpeg_quality > 100) {
    return absl::InvalidArgumentError(absl::StrCat("jpeg_quality must be 1..100, got ", jpeg_quality));
  }
  if (max_frames < 0 || max_duration_s < 0) return absl::InvalidArgumentError("frame and duration limits must be >= 0");
  if (frame_timeout.count() <= 0) return absl::InvalidArgumentError("frame_timeout must be > 0");
  return absl::OkStatus();
}

std::string DescribeOpenNiDrivers() {
  Dl_info info{};
  if (dladdr(reinterpret_cast<void*>(&oniInitialize), &info) == 0 || info.dli_fname == nullptr) {
    return "drivers folder unknown (libOpenNI2 not located)";
  }
  const fs::path library = fs::weakly_canonical(info.dli_fname);
  const fs::path ini = "/etc/openni2/OpenNI.ini";  // Debian's libopenni2-0 reads this one
  fs::path folder = ConfiguredRepository(ini);
  if (folder.is_relative()) folder = library.parent_path() / folder;
  std::vector<std::string> drivers;
  std::error_code error;
  for (const fs::directory_entry& entry : fs::directory_iterator(folder, error)) {
    const std::string name = entry.path().filename().string();
    if (name.size() > 3 && name.substr(name.size() - 3) == ".so") drivers.push_back(name);
  }
  std::sort(drivers.begin(), drivers.end());
  return absl::StrCat("drivers folder ", folder.string(), " (Repository of ", ini.string(), ", relative to ",
                      library.string(), "): ",
                      error ? absl::StrCat("cannot list it: ", error.message())
                            : drivers.empty() ? std::string("no drivers") : absl::StrJoin(drivers, ", "));
}

absl::StatusOr<std::vector<OpenNiDeviceInfo>> ListOpenNiDevices() {
  A3D_RETURN_IF_ERROR(InitializeOpenNi());
  openni::Array<openni::DeviceInfo> list;
  openni::OpenNI::enumerateDevices(&list);
  std::vector<OpenNiDeviceInfo> devices;
  for (int i = 0; i < list.getSize(); ++i) {
    devices.push_back({list[i].getUri(), list[i].getVendor(), list[i].getName(), list[i].getUsbVendorId(),
                       list[i].getUsbProductId()});
  }
  return devices;
}

absl::StatusOr<std::unique_ptr<CaptureSource>> OpenOpenNiSource(const OpenNiSourceOptions& options) {
  A3D_RETURN_IF_ERROR(options.Validate());
  auto source = std::make_unique<OpenNiSource>(options);
  A3D_RETURN_IF_ERROR(source->Open());
  return std::unique_ptr<CaptureSource>(std::move(source));
}

}  // namespace a3d::client
