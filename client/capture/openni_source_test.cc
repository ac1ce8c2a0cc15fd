// The OpenNI2 paths that need no hardware: no device attached, a missing .oni file,
// OpenNI2's own virtual "Dummy" device (its DummyDevice driver ships with libopenni2-0),
// and .oni playback of a file recorded from it. None of these may hang.
#include <openni2/OpenNI.h>

#include <chrono>
#include <iostream>
#include <thread>

#include "absl/strings/str_cat.h"
#include "client/capture/capture_test_data.h"
#include "client/capture/openni_source.h"
#include "core/scan/scan_reader.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace a3d::testing {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

bool DevicesAttached() {
  absl::StatusOr<std::vector<client::OpenNiDeviceInfo>> devices = client::ListOpenNiDevices();
  return devices.ok() && !devices->empty();
}

TEST(OpenNiSource, NoDeviceNamesWhatWasLookedFor) {
  if (DevicesAttached()) GTEST_SKIP() << "an OpenNI2 device is attached";
  const absl::StatusOr<std::unique_ptr<client::CaptureSource>> source = client::OpenOpenNiSource({});
  ASSERT_EQ(source.status().code(), absl::StatusCode::kNotFound) << source.status();
  const std::string message(source.status().message());
  EXPECT_THAT(message, HasSubstr("no OpenNI2 device found: OpenNI2's device list is empty"));
  EXPECT_THAT(message, HasSubstr("drivers folder /"));
  EXPECT_THAT(message, HasSubstr("OpenNI2/Drivers"));
  EXPECT_THAT(message, HasSubstr("libPS1080.so"));  // the Xtion / PrimeSense driver, found or named
  EXPECT_THAT(message, HasSubstr("--oni FILE"));
}

TEST(OpenNiSource, DriverDescriptionListsTheDriversFolder) {
  const std::string description = client::DescribeOpenNiDrivers();
  EXPECT_THAT(description, HasSubstr("drivers folder"));
  EXPECT_THAT(description, HasSubstr("libOniFile.so"));  // .oni playback is a driver too
}

TEST(OpenNiSource, MissingOniFileIsNotFoundNamingIt) {
  const TempDir dir;
  client::OpenNiSourceOptions options;
  options.oni_file = dir / "missing.oni";
  const absl::StatusOr<std::unique_ptr<client::CaptureSource>> source = client::OpenOpenNiSource(options);
  ASSERT_EQ(source.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(std::string(source.status().message()), HasSubstr("missing.oni: no such .oni file"));
}

TEST(OpenNiSource, UnknownUriNamesIt) {
  client::OpenNiSourceOptions options;
  options.device_uri = "no-such-device-uri";
  const absl::StatusOr<std::unique_ptr<client::CaptureSource>> source = client::OpenOpenNiSource(options);
  ASSERT_EQ(source.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(std::string(source.status().message()), HasSubstr("could not open device 'no-such-device-uri'"));
}

TEST(OpenNiSource, OptionsAreValidated) {
  client::OpenNiSourceOptions options;
  options.device_uri = "x";
  options.oni_file = "y.oni";
  EXPECT_THAT(std::string(options.Validate().message()), HasSubstr("not both"));
  options = {};
  options.jpeg_quality = 0;
  EXPECT_THAT(std::string(options.Validate().message()), HasSubstr("jpeg_quality"));
}

// OpenNI2's virtual device: 320x240 depth (1 mm) and RGB888 at 30 Hz, synthetic content.
absl::StatusOr<std::unique_ptr<client::CaptureSource>> OpenDummy(int frames, client::ColourEncoding encoding) {
  client::OpenNiSourceOptions options;
  options.device_uri = "Dummy";
  options.max_frames = frames;
  options.colour_encoding = encoding;
  return client::OpenOpenNiSource(options);
}

TEST(OpenNiSource, DummyDeviceFramesAssembleIntoAScan) {
  absl::StatusOr<std::unique_ptr<client::CaptureSource>> source = OpenDummy(6, client::ColourEncoding::kJpeg);
  if (!source.ok()) GTEST_SKIP() << "OpenNI2's Dummy device is not available: " << source.status();
  EXPECT_THAT((*source)->device(), HasSubstr("Dummy"));
  const std::vector<pb::CaptureRequest> messages = DrainSource(**source);
  ASSERT_GE(messages.size(), 4u);
  EXPECT_EQ(messages[0].file().path(), "camera.json");
  EXPECT_THAT(messages[0].file().data(), HasSubstr("\"depth_scale\": 1000"));
  int colour = 0, depth = 0;
  for (const pb::CaptureRequest& message : messages) {
    if (!message.has_rgbd()) continue;
    if (!message.rgbd().color().empty()) {
      ++colour;
      EXPECT_EQ(message.rgbd().color_encoding(), "jpeg");
    }
    depth += !message.rgbd().depth_png16().empty();
  }
  EXPECT_EQ(colour, 6);
  EXPECT_GE(depth, 5);
  pb::CaptureOpen open;
  open.set_kind(pb::CAPTURE_KIND_SCAN);
  const TempDir dir;
  const absl::Status status = AssembleMessages(open, messages, dir / "scan");  // checks 16-bit PNG depth
  ASSERT_TRUE(status.ok()) << status;
  absl::StatusOr<RgbdScan> scan = ReadScan(dir / "scan");
  ASSERT_TRUE(scan.ok()) << scan.status();
  EXPECT_EQ(scan->rgb.size(), 6u);
  EXPECT_EQ(scan->camera.width, 320);
  EXPECT_EQ(scan->depth_scale, 1000.0);
}

TEST(OpenNiSource, OniPlaybackOfARecordedFileEndsWithoutHanging) {
  // Record an .oni from the Dummy device with OpenNI2's own Recorder.
  ASSERT_EQ(openni::OpenNI::initialize(), openni::STATUS_OK);
  openni::Device device;
  if (device.open("Dummy") != openni::STATUS_OK) GTEST_SKIP() << "OpenNI2's Dummy device is not available";
  const TempDir dir;
  const std::string oni = (dir / "dummy.oni").string();
  {
    openni::VideoStream depth, colour;
    ASSERT_EQ(depth.create(device, openni::SENSOR_DEPTH), openni::STATUS_OK);
    ASSERT_EQ(colour.create(device, openni::SENSOR_COLOR), openni::STATUS_OK);
    ASSERT_EQ(depth.start(), openni::STATUS_OK);
    ASSERT_EQ(colour.start(), openni::STATUS_OK);
    openni::Recorder recorder;
    ASSERT_EQ(recorder.create(oni.c_str()), openni::STATUS_OK);
    ASSERT_EQ(recorder.attach(depth), openni::STATUS_OK);
    ASSERT_EQ(recorder.attach(colour), openni::STATUS_OK);
    ASSERT_EQ(recorder.start(), openni::STATUS_OK);
    openni::VideoStream* streams[] = {&depth, &colour};
    for (int k = 0; k < 12; ++k) {
      int ready = -1;
      ASSERT_EQ(openni::OpenNI::waitForAnyStream(streams, 2, &ready, 2000), openni::STATUS_OK);
      openni::VideoFrameRef frame;
      streams[ready]->readFrame(&frame);
    }
    recorder.stop();
    depth.stop();
    colour.stop();
    // The DummyDevice driver does not join its frame thread on stop (see openni_source.cc).
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    // Only now: destroying the recorder while the streams still deliver frames deadlocks
    // OpenNI2 (the destroy and a frame callback take the recorder's and the stream's locks
    // in opposite orders; seen once in ctest, hung for 10 minutes).
    recorder.destroy();
  }
  device.close();
  ASSERT_GT(fs::file_size(oni), 0u);

  client::OpenNiSourceOptions options;
  options.oni_file = oni;
  options.frame_timeout = std::chrono::milliseconds(1500);
  absl::StatusOr<std::unique_ptr<client::CaptureSource>> source = client::OpenOpenNiSource(options);
  ASSERT_TRUE(source.ok()) << source.status();
  EXPECT_THAT((*source)->device(), HasSubstr("OpenNI2 playback of"));
  // Debian's OpenNI2 2.2.0.33 delivers no frames when playing back files recorded from the
  // Dummy device (no real .oni sample is available to check a device recording). Either
  // the frames come, or the source ends with an error naming the file: it never hangs.
  std::vector<pb::CaptureRequest> messages;
  absl::Status status;
  while (true) {
    absl::StatusOr<std::optional<client::SourceMessage>> next = (*source)->Next();
    if (!next.ok()) {
      status = next.status();
      break;
    }
    if (!next->has_value()) break;
    messages.push_back((*next)->request);
  }
  std::cout << "oni playback: " << messages.size() << " messages; " << status << "\n";
  if (status.ok()) {
    EXPECT_GE(messages.size(), 2u);
  } else {
    EXPECT_EQ(status.code(), absl::StatusCode::kDeadlineExceeded);
    EXPECT_THAT(std::string(status.message()), HasSubstr("dummy.oni: no frame for 1500 ms"));
  }
}

TEST(OpenNiCommandLine, DevicesListsDriversAndDeviceWithoutHardwareFailsClearly) {
  const CommandResult devices = RunCommand(absl::StrCat(A3D_CAPTURE_BINARY, " devices"));
  EXPECT_EQ(devices.exit_code, 0) << devices.err;
  EXPECT_THAT(devices.out, HasSubstr("drivers folder"));
  if (DevicesAttached()) GTEST_SKIP() << "an OpenNI2 device is attached";
  EXPECT_THAT(devices.out, HasSubstr("no OpenNI2 devices"));
  const CommandResult device =
      RunCommand(absl::StrCat(A3D_CAPTURE_BINARY, " --server 127.0.0.1:1 --token t --study 1 device"));
  EXPECT_EQ(device.exit_code, 1);
  EXPECT_THAT(device.err, HasSubstr("no OpenNI2 device found"));
  const CommandResult oni = RunCommand(
      absl::StrCat(A3D_CAPTURE_BINARY, " --server 127.0.0.1:1 --token t --study 1 device --oni /nonexistent/a.oni"));
  EXPECT_EQ(oni.exit_code, 1);
  EXPECT_THAT(oni.err, HasSubstr("/nonexistent/a.oni: no such .oni file"));
}

}  // namespace
}  // namespace a3d::testing
