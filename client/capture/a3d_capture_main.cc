// a3d-capture: the device-side capture agent. Streams a scan folder, an ETG recording or a
// live OpenNI2 device to a3d-server (docs/capture.md). Exit status: 0 registered, 1 failure
// (the message says what and where), 2 usage error.

#include <unistd.h>

#include <atomic>
#include <csignal>
#include <cstdio>
#include <iostream>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "absl/strings/str_join.h"
#include "client/capture/capture_agent.h"
#include "client/capture/openni_source.h"
#include "client/capture/recording_source.h"
#include "client/capture/scan_folder_source.h"
#include "core/importers/detect.h"
#include "core/util/logging.h"

namespace {

namespace pb = ::attention3d::v1;
using a3d::client::CaptureSource;

std::atomic<bool> g_stop_requested{false};
bool g_progress_shown = false;  // a progress line is open on stderr

// First Ctrl-C: stop reading the device and finish the capture; a second one kills.
void OnInterrupt(int) {
  g_stop_requested = true;
  std::signal(SIGINT, SIG_DFL);
}

struct CommonFlags {
  std::string server;
  std::string token;
  std::string tls_ca;
  std::string tls_server_name;
  int64_t study_id = 0;
  std::string name;
  std::string speed = "realtime";
  int window = 64;
  bool quiet = false;
};

struct DeviceFlags {
  std::string uri;
  std::string oni;
  std::string colour = "jpeg";
  int jpeg_quality = 95;
  int64_t frames = 0;
  double duration_s = 0;
};

std::string MiB(int64_t bytes) { return fmt::format("{:.1f} MiB", static_cast<double>(bytes) / (1 << 20)); }

// One line on stderr, rewritten in place on a terminal.
void PrintProgress(const a3d::client::CaptureProgress& p) {
  static const bool terminal = isatty(fileno(stderr)) != 0;
  const std::string line = fmt::format("capture: read {}, sent {} messages ({}), acked {}{}{}", p.messages_read,
                                       p.messages_sent, MiB(p.bytes_sent), p.committed_seq,
                                       p.reconnects > 0 ? fmt::format(", reconnects {}", p.reconnects) : "",
                                       p.finishing ? ", finishing" : "");
  std::cerr << (terminal ? "\r" : "") << line << (terminal ? "\x1b[K" : "\n") << std::flush;
  g_progress_shown = terminal;
}

int Fail(const std::string& what, const absl::Status& status) {
  std::cerr << (g_progress_shown ? "\n" : "") << "a3d-capture " << what << ": error: " << status.message() << "\n";
  return 1;
}

int Stream(const CommonFlags& flags, const std::string& what, pb::CaptureOpen open, CaptureSource& source) {
  a3d::client::CaptureAgentOptions options;
  options.channel.address = flags.server;
  options.channel.token = flags.token;
  options.channel.tls_ca_file = flags.tls_ca;
  options.channel.tls_server_name = flags.tls_server_name;
  options.window = flags.window;
  options.speed = flags.speed == "fast" ? a3d::client::CaptureSpeed::kFast : a3d::client::CaptureSpeed::kRealtime;
  if (!flags.quiet) options.on_progress = PrintProgress;
  open.mutable_study_id()->set_value(flags.study_id);
  open.set_name(flags.name);
  const absl::StatusOr<a3d::client::CaptureResult> result = a3d::client::RunCaptureAgent(options, open, source);
  if (!result.ok()) return Fail(what, result.status());
  if (g_progress_shown) std::cerr << "\n";
  const bool scan = result->kind == pb::CAPTURE_KIND_SCAN;
  std::cout << fmt::format("registered {} {} (capture session {}, {} messages); ingest job {}\n",
                           scan ? "scan" : "recording", scan ? result->scan_id : result->recording_id,
                           result->session_id, result->last_seq, result->ingest_job_id);
  return 0;
}

int ListDevices() {
  const absl::StatusOr<std::vector<a3d::client::OpenNiDeviceInfo>> devices = a3d::client::ListOpenNiDevices();
  if (!devices.ok()) return Fail("devices", devices.status());
  for (const a3d::client::OpenNiDeviceInfo& device : *devices) {
    std::cout << fmt::format("{}  {} {}  (USB {:04x}:{:04x})\n", device.uri, device.vendor, device.name,
                             device.usb_vendor_id, device.usb_product_id);
  }
  if (devices->empty()) std::cout << "no OpenNI2 devices\n";
  std::cout << a3d::client::DescribeOpenNiDrivers() << "\n";
  return 0;
}

// Options every streaming subcommand needs; CLI11 cannot require them for some
// subcommands only, so they are checked here.
int CheckStreamingFlags(const CommonFlags& flags, const std::string& what) {
  std::vector<std::string> missing;
  if (flags.server.empty()) missing.push_back("--server");
  if (flags.token.empty()) missing.push_back("--token (or A3D_TOKEN)");
  if (flags.study_id <= 0) missing.push_back("--study");
  if (missing.empty()) return 0;
  std::cerr << "a3d-capture " << what << ": missing " << absl::StrJoin(missing, ", ") << "\nRun with --help for more information.\n";
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  a3d::InitLoggingFromEnvironment();
  CLI::App app{
      "a3d-capture: stream an RGB-D scan or an eye-tracking recording to a3d-server.\n"
      "Replays a scan folder or an ETG recording at recorded speed (or as fast as possible), or streams\n"
      "a live OpenNI2 device (ASUS Xtion, PrimeSense) or an .oni file. Resumes after a dropped\n"
      "connection without duplicating or losing data. Prints the registered scan or recording id."};
  app.require_subcommand(1);
  app.fallthrough();
  app.footer(
      "Examples:\n"
      "  a3d-capture --server localhost:50051 --token $T --study 1 scan capture/scan\n"
      "  a3d-capture --server localhost:50051 --token $T --study 1 --speed fast \\\n"
      "      recording capture/recordings/P01 --participant P01\n"
      "  a3d-capture --server localhost:50051 --token $T --study 1 device --frames 900\n"
      "  a3d-capture devices\n"
      "Run 'a3d-capture SUBCOMMAND --help' for the options of each. Protocol: docs/capture.md");

  CommonFlags flags;
  app.add_option("--server", flags.server, "a3d-server gRPC address, host:port")->envname("A3D_SERVER");
  app.add_option("--token", flags.token, "API token with the capture role")->envname("A3D_TOKEN");
  app.add_option("--tls-ca", flags.tls_ca, "PEM file of the CA that signed the server's certificate (enables TLS)")
      ->check(CLI::ExistingFile);
  app.add_option("--tls-server-name", flags.tls_server_name, "Name to check in the server certificate");
  app.add_option("--study", flags.study_id, "Study id the capture belongs to");
  app.add_option("--name", flags.name, "Name of the scan or recording (default: the server's)");
  app.add_option("--speed", flags.speed, "realtime: at the recorded pace; fast: as fast as acks allow")
      ->check(CLI::IsMember({"realtime", "fast"}))->default_val("realtime");
  app.add_option("--window", flags.window, "Unacknowledged messages in flight at most (backpressure)")
      ->check(CLI::PositiveNumber)->default_val(64);
  app.add_flag("--quiet", flags.quiet, "No progress line on stderr");

  std::string scan_dir;
  CLI::App* scan_cmd = app.add_subcommand("scan", "Replay a scan folder (TUM layout, or image folders)");
  scan_cmd->add_option("dir", scan_dir, "Scan folder")->required()->check(CLI::ExistingDirectory);

  std::string recording_path, participant, format = "auto", video;
  CLI::App* recording_cmd = app.add_subcommand("recording", "Replay an eye-tracking recording (any supported format)");
  recording_cmd->add_option("path", recording_path, "Recording folder or gaze file")->required()->check(CLI::ExistingPath);
  recording_cmd->add_option("--participant", participant, "Participant label (created in the study if new)")->required();
  recording_cmd->add_option("--format", format, "auto, " + absl::StrJoin(a3d::RecordingFormatNames(), ", "))
      ->default_val("auto");
  recording_cmd->add_option("--video", video, "Scene video to use with the gaze data")->check(CLI::ExistingFile);

  DeviceFlags device;
  CLI::App* device_cmd = app.add_subcommand(
      "device", "Stream RGB-D frames from an OpenNI2 device (the first one unless --uri) or an .oni file");
  CLI::Option* uri_option = device_cmd->add_option("--uri", device.uri, "OpenNI2 device URI (see 'devices')");
  device_cmd->add_option("--oni", device.oni, "Play back this .oni recording through OpenNI2")->excludes(uri_option);
  device_cmd->add_option("--color", device.colour, "Colour encoding: jpeg or png (depth is always 16-bit PNG)")
      ->check(CLI::IsMember({"jpeg", "png"}))->default_val("jpeg");
  device_cmd->add_option("--jpeg-quality", device.jpeg_quality, "JPEG quality 1..100")
      ->check(CLI::Range(1, 100))->default_val(95);
  device_cmd->add_option("--frames", device.frames, "Stop after this many colour frames (0: until Ctrl-C or end of file)")
      ->check(CLI::NonNegativeNumber);
  device_cmd->add_option("--duration", device.duration_s, "Stop after this many seconds of device time (0: no limit)")
      ->check(CLI::NonNegativeNumber);

  CLI::App* devices_cmd = app.add_subcommand("devices", "List the OpenNI2 devices and drivers (no server needed)");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& error) {
    return app.exit(error) == 0 ? 0 : 2;  // --help is 0; every usage error is 2
  }
  if (devices_cmd->parsed()) return ListDevices();

  const std::string what = scan_cmd->parsed() ? "scan" : recording_cmd->parsed() ? "recording" : "device";
  if (const int usage = CheckStreamingFlags(flags, what); usage != 0) return usage;
  pb::CaptureOpen open;
  absl::StatusOr<std::unique_ptr<CaptureSource>> source;
  if (scan_cmd->parsed()) {
    source = a3d::client::OpenScanFolderSource(scan_dir);
  } else if (recording_cmd->parsed()) {
    a3d::client::RecordingSourceOptions options;
    options.format = format;
    if (!video.empty()) options.import.video_path = video;
    open.set_participant_label(participant);
    source = a3d::client::OpenRecordingSource(recording_path, options);
  } else {
    a3d::client::OpenNiSourceOptions options;
    options.device_uri = device.uri;
    options.oni_file = device.oni;
    options.colour_encoding = device.colour == "png" ? a3d::client::ColourEncoding::kPng : a3d::client::ColourEncoding::kJpeg;
    options.jpeg_quality = device.jpeg_quality;
    options.max_frames = device.frames;
    options.max_duration_s = device.duration_s;
    options.should_stop = [] { return g_stop_requested.load(); };
    std::signal(SIGINT, OnInterrupt);
    source = a3d::client::OpenOpenNiSource(options);
  }
  if (!source.ok()) return Fail(what, source.status());
  return Stream(flags, what, open, **source);
}
