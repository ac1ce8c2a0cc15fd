#include "core/sim/generator.h"

#include <chrono>
#include <cmath>
#include <deque>
#include <future>
#include <mutex>
#include <condition_variable>
#include <thread>
#include <random>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "absl/strings/str_cat.h"
#include "core/capture/recording_io.h"
#include "core/eval/aoi_stats.h"
#include "core/mesh/ply_io.h"
#include "core/raycast/raycast_scene.h"
#include "core/roi/roi_definitions.h"
#include "core/scan/scan_text.h"
#include "core/scan/tum_format.h"
#include "core/sim/depth_model.h"
#include "core/sim/eda_model.h"
#include "core/sim/imu_model.h"
#include "core/sim/eye_model.h"
#include "core/sim/previews.h"
#include "core/sim/renderer.h"
#include "core/sim/roi_polygons.h"
#include "core/sim/scene_builder.h"
#include "core/util/file_io.h"
#include "core/util/logging.h"
#include "core/util/status.h"

namespace a3d::sim {
namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

struct Context {
  const SimConfig& config;
  const SimScene& scene;
  const Renderer& renderer;
  const RaycastScene& raycast;
  fs::path dir;              // staging folder
  const Progress& progress;
  std::vector<uint8_t> face_seen_by_scan;
};

std::vector<int64_t> FrameTimes(int64_t start_ns, int64_t end_ns, double rate_hz) {
  std::vector<int64_t> times;
  for (int64_t k = 0;; ++k) {
    const int64_t t = start_ns + static_cast<int64_t>(std::llround(k * 1e9 / rate_hz));
    if (t > end_ns) break;
    times.push_back(t);
  }
  return times;
}

absl::Status WriteImage(const fs::path& path, const cv::Mat& image) {
  try {
    if (cv::imwrite(path.string(), image)) return absl::OkStatus();
  } catch (const cv::Exception& error) {
    return absl::InternalError(absl::StrCat(path.string(), ": ", error.what()));
  }
  return absl::InternalError(absl::StrCat(path.string(), ": cannot write image"));
}

RenderOptions WithSupersampling(int supersampling) {
  RenderOptions options;
  options.supersampling = supersampling;
  return options;
}

// ------------------------------------------------------------------ scan
struct ScanResult {
  std::vector<TimedPose> rgb_poses;
  std::vector<TimedPose> hd_poses;
  std::vector<std::pair<int64_t, std::map<int, std::vector<cv::Point2f>>>> hd_polygons;
  cv::Mat preview_colour, preview_depth;
};

// Encodes and writes frames on a worker thread while the next frame renders; at most
// `kMaxPending` frames wait, so memory stays bounded.
class AsyncWriter {
 public:
  ~AsyncWriter() { (void)Drain(); }
  absl::Status Submit(std::function<absl::Status()> job) {
    constexpr size_t kMaxPending = 3;
    pending_.push_back(std::async(std::launch::async, std::move(job)));
    if (pending_.size() < kMaxPending) return absl::OkStatus();
    absl::Status status = pending_.front().get();
    pending_.pop_front();
    return status;
  }
  absl::Status Drain() {
    absl::Status first;
    for (auto& future : pending_) {
      absl::Status status = future.get();
      if (first.ok()) first = status;
    }
    pending_.clear();
    return first;
  }

 private:
  std::deque<std::future<absl::Status>> pending_;
};

absl::Status RenderScanFrames(Context& ctx, const PoseTrack& path, RgbdScan* scan, ScanResult* result) {
  const std::vector<int64_t> times = FrameTimes(path.start_ns(), path.end_ns(), ctx.config.scan.rate_hz);
  const RenderOptions options = WithSupersampling(ctx.config.scan.supersampling);
  AsyncWriter writer;
  std::mutex seen_mutex;
  for (size_t k = 0; k < times.size(); ++k) {
    A3D_RETURN_IF_ERROR(ctx.progress.CheckCancelled("scan rendering"));
    const Rigid3d world_from_camera = path.Pose(times[k]);
    auto frame = std::make_shared<RenderedFrame>(ctx.renderer.Render(ctx.config.scan.camera, world_from_camera, options));
    const std::string stamp = FormatNsAsSeconds(times[k]);
    scan->rgb.push_back({times[k], "rgb/" + stamp + ".png"});
    scan->depth.push_back({times[k], "depth/" + stamp + ".png"});
    result->rgb_poses.push_back({times[k], world_from_camera});
    const bool keep_for_preview = k == times.size() / 3;
    A3D_RETURN_IF_ERROR(writer.Submit([&ctx, &seen_mutex, frame, stamp, k, keep_for_preview, result]() -> absl::Status {
      const cv::Mat depth = SimulateDepthSensor(frame->depth_m, frame->cos_incidence, ctx.config.depth,
                                                ctx.config.seed * 7919u + static_cast<uint32_t>(k));
      {
        std::lock_guard<std::mutex> lock(seen_mutex);
        MarkVisibleFaces(frame->face_id, depth > 0, &ctx.face_seen_by_scan);
        if (keep_for_preview) {
          result->preview_colour = frame->colour_bgr.clone();
          result->preview_depth = depth.clone();
        }
      }
      A3D_RETURN_IF_ERROR(WriteImage(ctx.dir / "scan" / "rgb" / (stamp + ".png"), frame->colour_bgr));
      return WriteImage(ctx.dir / "scan" / "depth" / (stamp + ".png"), depth);
    }));
    ctx.progress.Report(0.6 * (k + 1) / times.size(), "scan frames");
  }
  return writer.Drain();
}

absl::Status RenderHdFrames(Context& ctx, const PoseTrack& path, RgbdScan* scan, ScanResult* result) {
  const HdStreamConfig& hd = ctx.config.hd;
  const RenderOptions options = WithSupersampling(hd.supersampling);
  HdColourStream stream{hd.camera, hd.rgb_from_hd, "hd_rgb.txt", {}};
  AsyncWriter writer;
  for (int64_t t : FrameTimes(path.start_ns(), path.end_ns(), hd.rate_hz)) {
    A3D_RETURN_IF_ERROR(ctx.progress.CheckCancelled("HD rendering"));
    const Rigid3d world_from_hd = path.Pose(t) * hd.rgb_from_hd;
    const RenderedFrame frame = ctx.renderer.Render(hd.camera, world_from_hd, options);
    const std::string name = "hd_rgb/" + FormatNsAsSeconds(t) + ".jpg";
    A3D_RETURN_IF_ERROR(writer.Submit([path = ctx.dir / "scan" / name, image = frame.colour_bgr] { return WriteImage(path, image); }));
    stream.images.push_back({t, name});
    result->hd_poses.push_back({t, world_from_hd});
    result->hd_polygons.emplace_back(t, VisibleRoiPolygons(frame.face_id, ctx.scene.mesh));
  }
  scan->hd = std::move(stream);
  return writer.Drain();
}

absl::StatusOr<ScanResult> WriteScan(Context& ctx) {
  A3D_ASSIGN_OR_RETURN(const PoseTrack path, MakeScanPath(ctx.scene, ctx.config.scan_path));
  for (const char* sub : {"scan/rgb", "scan/depth", "scan/hd_rgb"}) fs::create_directories(ctx.dir / sub);
  RgbdScan scan;
  scan.root = ctx.dir / "scan";
  scan.camera = ctx.config.scan.camera;
  scan.depth_scale = ctx.config.depth.depth_scale;
  ScanResult result;
  const auto start = std::chrono::steady_clock::now();
  A3D_RETURN_IF_ERROR(RenderScanFrames(ctx, path, &scan, &result));
  const auto scan_done = std::chrono::steady_clock::now();
  A3D_RETURN_IF_ERROR(RenderHdFrames(ctx, path, &scan, &result));
  A3D_LOG_INFO("scan rendering {:.1f} s, HD {:.1f} s", std::chrono::duration<double>(scan_done - start).count(),
               std::chrono::duration<double>(std::chrono::steady_clock::now() - scan_done).count());
  A3D_RETURN_IF_ERROR(WriteTumScan(scan, ctx.dir / "scan"));
  A3D_LOG_INFO("scan: {} RGB-D frames, {} HD frames", scan.rgb.size(), scan.hd->images.size());
  return result;
}

// ------------------------------------------------------------------ ETG
// Blurs along the image motion of the view centre during the exposure: the average of
// copies shifted along the motion (a box filter along a line), at most 9 taps.
cv::Mat MotionBlur(const cv::Mat& image, const Eigen::Vector2d& motion_px) {
  const double length = motion_px.norm();
  if (length < 2) return image;
  const int taps = std::min(9, static_cast<int>(std::ceil(length)));
  cv::Mat sum(image.size(), CV_16UC3, cv::Scalar::all(0)), shifted, wide;
  for (int k = 0; k < taps; ++k) {
    const Eigen::Vector2d offset = motion_px * ((k + 0.5) / taps - 0.5);
    const cv::Mat shift = (cv::Mat_<double>(2, 3) << 1, 0, std::round(offset.x()), 0, 1, std::round(offset.y()));
    cv::warpAffine(image, shifted, shift, image.size(), cv::INTER_NEAREST, cv::BORDER_REPLICATE);
    shifted.convertTo(wide, CV_16UC3);
    sum += wide;
  }
  cv::Mat out;
  sum.convertTo(out, CV_8UC3, 1.0 / taps);
  return out;
}

// Image motion of the view centre over the exposure, in pixels.
Eigen::Vector2d ImageMotion(const Camera& camera, const PoseTrack& head, int64_t t, double exposure_s) {
  const int64_t half = static_cast<int64_t>(exposure_s * 0.5e9);
  const Eigen::Vector3d p_world = head.Pose(t) * Eigen::Vector3d(0, 0, 3.0);
  const auto a = camera.Project(head.Pose(t - half).Inverse() * p_world);
  const auto b = camera.Project(head.Pose(t + half).Inverse() * p_world);
  return a && b ? Eigen::Vector2d(*b - *a) : Eigen::Vector2d::Zero();
}

// Exposure excursions (automatic gain lagging behind the scene) and sensor noise.
cv::Mat ExposeAndAddNoise(const cv::Mat& image, double gain, double noise_sigma, uint64_t seed) {
  cv::Mat out;
  image.convertTo(out, CV_16SC3, gain);
  if (noise_sigma > 0) {
    cv::Mat noise(image.size(), CV_16SC3);
    cv::RNG rng(seed);
    rng.fill(noise, cv::RNG::NORMAL, 0, noise_sigma);
    out += noise;
  }
  out.convertTo(out, CV_8UC3);
  return out;
}

// Post-processes and encodes frames in order on its own thread while the next frames
// render (libx264 at 1280x960 costs about as much as rendering).
class VideoSink {
 public:
  explicit VideoSink(cv::VideoWriter writer) : writer_(std::move(writer)), thread_([this] { Run(); }) {}
  ~VideoSink() { Close(); }
  void Push(std::function<cv::Mat()> make_frame) {
    std::unique_lock<std::mutex> lock(mutex_);
    not_full_.wait(lock, [this] { return queue_.size() < 3; });
    queue_.push_back(std::move(make_frame));
    not_empty_.notify_one();
  }
  void Close() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      closed_ = true;
      not_empty_.notify_one();
    }
    if (thread_.joinable()) thread_.join();
  }

 private:
  void Run() {
    for (;;) {
      std::function<cv::Mat()> job;
      {
        std::unique_lock<std::mutex> lock(mutex_);
        not_empty_.wait(lock, [this] { return closed_ || !queue_.empty(); });
        if (queue_.empty()) return;
        job = std::move(queue_.front());
        queue_.pop_front();
        not_full_.notify_one();
      }
      writer_.write(job());
    }
  }
  cv::VideoWriter writer_;
  std::mutex mutex_;
  std::condition_variable not_empty_, not_full_;
  std::deque<std::function<cv::Mat()>> queue_;
  bool closed_ = false;
  std::thread thread_;
};

absl::StatusOr<cv::VideoWriter> OpenVideo(const fs::path& path, double fps, cv::Size size) {
  // H.264 where FFmpeg has an encoder for it, else MPEG-4 part 2; both are real compression.
  for (const int fourcc : {cv::VideoWriter::fourcc('a', 'v', 'c', '1'), cv::VideoWriter::fourcc('m', 'p', '4', 'v')}) {
    cv::VideoWriter writer(path.string(), cv::CAP_FFMPEG, fourcc, fps, size);
    if (writer.isOpened()) return writer;
  }
  return absl::InternalError(absl::StrCat(path.string(), ": no MP4 encoder available through OpenCV/FFmpeg"));
}

struct EtgResult {
  std::string name;
  std::vector<TimedPose> frame_poses;
  cv::Mat preview;  // a frame with its gaze point
  ParticipantAoiStats aoi;
};

void DrawGazeMark(const std::vector<GazeSample>& gaze, int64_t t, cv::Mat* image) {
  for (const GazeSample& s : gaze) {
    if (s.timestamp_ns >= t && s.valid) {
      cv::circle(*image, cv::Point(s.gaze_px.x(), s.gaze_px.y()), 18, cv::Scalar(0, 0, 255), 3);
      return;
    }
  }
}

absl::Status RenderEtgVideo(Context& ctx, const PoseTrack& head, const std::vector<int64_t>& frame_times,
                            const fs::path& video_path, const std::vector<GazeSample>& gaze, EtgResult* result) {
  const EtgConfig& etg = ctx.config.etg;
  A3D_ASSIGN_OR_RETURN(cv::VideoWriter writer, OpenVideo(video_path, etg.video_fps, {etg.camera.width, etg.camera.height}));
  VideoSink sink(std::move(writer));
  const RenderOptions options = WithSupersampling(etg.supersampling);
  for (size_t k = 0; k < frame_times.size(); ++k) {
    A3D_RETURN_IF_ERROR(ctx.progress.CheckCancelled("ETG rendering"));
    const int64_t t = frame_times[k];
    const Rigid3d world_from_camera = head.Pose(t);
    cv::Mat image = ctx.renderer.Render(etg.camera, world_from_camera, options).colour_bgr;
    const Eigen::Vector2d motion = etg.motion_blur > 0 ? ImageMotion(etg.camera, head, t, etg.motion_blur / etg.video_fps)
                                                       : Eigen::Vector2d::Zero();
    const double phase = (t - frame_times.front()) * 1e-9;
    const double gain = 1.0 + etg.exposure_variation * (0.7 * std::sin(2 * M_PI * phase / 11.0) + 0.3 * std::sin(2 * M_PI * phase / 3.7));
    const uint64_t seed = ctx.config.seed * 1000003ull + k;
    result->frame_poses.push_back({t, world_from_camera});
    const bool preview = k == frame_times.size() / 2;
    if (preview) {
      result->preview = ExposeAndAddNoise(MotionBlur(image, motion), gain, etg.sensor_noise, seed);
      DrawGazeMark(gaze, t, &result->preview);
    }
    sink.Push([image, motion, gain, seed, noise = etg.sensor_noise] {
      return ExposeAndAddNoise(MotionBlur(image, motion), gain, noise, seed);
    });
  }
  sink.Close();
  return absl::OkStatus();
}

struct GazeTruthRow {
  int64_t timestamp_ns;
  std::string event;
  Eigen::Vector2d px_true;
  Eigen::Vector3d eye_world;
  std::optional<Eigen::Vector3d> point_world;
  int face_id = -1, roi_id = -1;
};

std::string EventName(EyeEvent type) { return std::string(EyeEventName(type)); }

GazeEventType ToAoiEvent(EyeEvent type) {
  switch (type) {
    case EyeEvent::kFixation: return GazeEventType::kFixation;
    case EyeEvent::kSaccade: return GazeEventType::kSaccade;
    case EyeEvent::kPursuit: return GazeEventType::kPursuit;
    case EyeEvent::kBlink: return GazeEventType::kBlink;
  }
  return GazeEventType::kUnknown;
}

std::string FormatGazeTruth(const std::vector<GazeTruthRow>& rows) {
  std::string out = "timestamp_ns,event,gaze_x_px,gaze_y_px,eye_x_m,eye_y_m,eye_z_m,point_x_m,point_y_m,point_z_m,face_id,roi_id\n";
  for (const GazeTruthRow& r : rows) {
    const std::string point = r.point_world ? fmt::format("{},{},{}", r.point_world->x(), r.point_world->y(), r.point_world->z()) : ",,";
    out += fmt::format("{},{},{},{},{},{},{},{},{},{}\n", r.timestamp_ns, r.event, r.px_true.x(), r.px_true.y(), r.eye_world.x(),
                       r.eye_world.y(), r.eye_world.z(), point, r.face_id, r.roi_id);
  }
  return out;
}

// Gaze pixels (measured, as the glasses would report them) and the truth behind each.
void MapGaze(const Context& ctx, const PoseTrack& head, const EyeTrace& trace, Recording* recording,
             std::vector<GazeTruthRow>* truth, std::vector<AoiSample>* aoi) {
  const Camera& camera = ctx.config.etg.camera;
  for (const EyeSample& eye : trace.samples) {
    const Rigid3d world_from_camera = head.Pose(eye.timestamp_ns);
    GazeSample sample;
    sample.timestamp_ns = eye.timestamp_ns;
    const auto measured = camera.Project(eye.measured_dir_camera);
    sample.valid = !eye.blink && measured && camera.IsInImage(*measured);
    if (sample.valid) sample.gaze_px = *measured;
    recording->gaze.push_back(sample);
    GazeTruthRow row{eye.timestamp_ns, EventName(eye.event), camera.Project(eye.true_dir_camera).value_or(Eigen::Vector2d(NAN, NAN)),
                     world_from_camera.translation, std::nullopt};
    const Eigen::Vector3d dir_world = world_from_camera.rotation * eye.true_dir_camera;
    const RayHit hit = ctx.raycast.Cast(world_from_camera.translation.cast<float>(), dir_world.cast<float>());
    if (hit.hit() && eye.event != EyeEvent::kBlink) {
      row.point_world = world_from_camera.translation + dir_world * hit.distance_m;
      row.face_id = hit.face_id;
      row.roi_id = ctx.scene.mesh.face_roi[hit.face_id];
    }
    truth->push_back(row);
    aoi->push_back({eye.timestamp_ns, row.roi_id, ToAoiEvent(eye.event)});
  }
}

void AddEvents(const EyeTrace& trace, Recording* recording) {
  for (const EyeEventInterval& event : trace.events) {
    recording->events.push_back({EventName(event.type), event.start_ns, event.end_ns, ""});
  }
}

absl::StatusOr<EtgResult> WriteParticipant(Context& ctx, int index) {
  const EtgConfig& etg = ctx.config.etg;
  EtgResult result;
  result.name = fmt::format("P{:02d}", index + 1);
  ParticipantOptions participant = etg.participant;
  participant.seed = ctx.config.seed * 1000u + static_cast<uint32_t>(index);
  A3D_ASSIGN_OR_RETURN(const ParticipantPlan plan, MakeParticipantPlan(ctx.scene, participant));
  const int64_t start = plan.head.start_ns();
  int64_t end = plan.head.end_ns();
  if (etg.max_duration_s > 0) end = std::min(end, start + static_cast<int64_t>(etg.max_duration_s * 1e9));
  EyeModelOptions eye_options;
  eye_options.gaze_rate_hz = etg.gaze_rate_hz;
  eye_options.seed = participant.seed;
  eye_options.noise_deg = etg.gaze_noise_deg;
  eye_options.calibration_bias_deg = {etg.gaze_bias_yaw_deg, etg.gaze_bias_pitch_deg};
  std::vector<GazeTarget> targets;
  for (const auto& target : plan.targets) targets.push_back({target.p_world, target.earliest_ns, target.roi_id});
  A3D_ASSIGN_OR_RETURN(const EyeTrace trace, SimulateEyeMovements(eye_options, [&](int64_t t) { return plan.head.Pose(t); },
                                                                  start, end, targets));
  Recording recording;
  recording.source_format = "a3d_sim";
  recording.device = "a3d-sim eye-tracking glasses";
  recording.scene_camera = etg.camera;
  recording.scene_video.width = etg.camera.width;
  recording.scene_video.height = etg.camera.height;
  recording.scene_video.frame_timestamps_ns = FrameTimes(start, end, etg.video_fps);
  recording.metadata["participant"] = result.name;
  std::vector<GazeTruthRow> truth;
  std::vector<AoiSample> aoi;
  MapGaze(ctx, plan.head, trace, &recording, &truth, &aoi);
  AddEvents(trace, &recording);
  std::vector<int64_t> stimuli;
  for (const EyeEventInterval& event : trace.events) {
    if (event.type == EyeEvent::kFixation && event.target_index >= 0 && plan.targets[event.target_index].roi_id > 0) {
      stimuli.push_back(event.start_ns);
    }
  }
  EdaOptions eda;
  eda.seed = participant.seed;
  recording.streams.push_back(SimulateEda(eda, start, end, stimuli));
  if (etg.imu.rate_hz > 0) {
    ImuOptions imu = etg.imu;
    imu.seed = participant.seed;
    recording.streams.push_back(SimulateImu(imu, plan.head, start, end));
  }
  const fs::path video = ctx.dir / ".work" / (result.name + ".mp4");
  fs::create_directories(video.parent_path());
  const auto video_start = std::chrono::steady_clock::now();
  A3D_RETURN_IF_ERROR(RenderEtgVideo(ctx, plan.head, recording.scene_video.frame_timestamps_ns, video, recording.gaze, &result));
  A3D_LOG_INFO("{}: video {:.1f} s", result.name, std::chrono::duration<double>(std::chrono::steady_clock::now() - video_start).count());
  recording.scene_video.video_path = video;
  A3D_RETURN_IF_ERROR(WriteNeutralRecording(recording, ctx.dir / "recordings" / result.name));
  fs::remove(video);
  const fs::path truth_dir = ctx.dir / "groundtruth" / "recordings" / result.name;
  fs::create_directories(truth_dir);
  A3D_RETURN_IF_ERROR(WriteFileAtomically(truth_dir / "camera_trajectory.txt", FormatTumTrajectory(result.frame_poses)));
  A3D_RETURN_IF_ERROR(WriteFileAtomically(truth_dir / "gaze_truth.csv", FormatGazeTruth(truth)));
  A3D_ASSIGN_OR_RETURN(result.aoi, ComputeAoiStats(aoi));
  A3D_LOG_INFO("{}: {} gaze samples, {} video frames", result.name, recording.gaze.size(), result.frame_poses.size());
  return result;
}

// ------------------------------------------------------------------ ground truth files
absl::Status WriteSceneTruth(const Context& ctx) {
  TriangleMesh mesh;
  mesh.vertices = ctx.scene.mesh.vertices;
  mesh.faces = ctx.scene.mesh.faces;
  mesh.face_roi = ctx.scene.mesh.face_roi;
  mesh.face_visible = ctx.face_seen_by_scan;
  A3D_RETURN_IF_ERROR(WritePly(mesh, ctx.dir / "groundtruth" / "scene.ply"));
  json rois = json::array();
  for (const SimRoi& roi : ctx.scene.rois) {
    json corners = json::array();
    for (const Eigen::Vector3f& c : roi.corners_world) corners.push_back({c.x(), c.y(), c.z()});
    rois.push_back({{"id", roi.id}, {"name", roi.name}, {"product", roi.product},
                    {"reference", "references/" + roi.product + ".png"}, {"corners_world", corners}});
  }
  return WriteFileAtomically(ctx.dir / "groundtruth" / "rois.json", json{{"rois", rois}}.dump(1) + "\n");
}

absl::Status WriteRoi2d(const Context& ctx, const ScanResult& scan) {
  std::string out = "frame_index,timestamp_ns,roi_id,polygon_px\n";
  for (size_t k = 0; k < scan.hd_polygons.size(); ++k) {
    for (const auto& [roi, polygon] : scan.hd_polygons[k].second) {
      std::string points;
      for (const cv::Point2f& p : polygon) points += fmt::format("{}{} {}", points.empty() ? "" : " ", p.x, p.y);
      out += fmt::format("{},{},{},\"{}\"\n", k, scan.hd_polygons[k].first, roi, points);
    }
  }
  return WriteFileAtomically(ctx.dir / "groundtruth" / "roi2d.csv", out);
}

absl::Status WriteReferences(const Context& ctx) {
  fs::create_directories(ctx.dir / "references");
  std::map<std::string, std::vector<int>> rois_by_product;
  for (const SimRoi& roi : ctx.scene.rois) rois_by_product[roi.product].push_back(roi.id);
  json index = json::array();
  for (const auto& [product, ids] : rois_by_product) {
    const SimRoi& first = ctx.scene.rois[ids.front() - 1];
    A3D_RETURN_IF_ERROR(WriteImage(ctx.dir / "references" / (product + ".png"), ctx.scene.textures[first.texture]));
    index.push_back({{"product", product}, {"image", product + ".png"}, {"roi_ids", ids}});
  }
  A3D_RETURN_IF_ERROR(
      WriteFileAtomically(ctx.dir / "references" / "references.json", json{{"references", index}}.dump(1) + "\n"));
  // What a lab would upload: one ROI per product (docs/rois.md).
  A3D_ASSIGN_OR_RETURN(const std::vector<roi::RoiDefinition> definitions,
                       roi::RoiDefinitionsFromReferences(ctx.dir / "references" / "references.json"));
  return roi::WriteRoiDefinitionsJson(definitions, ctx.dir / "references" / "roi_definitions.json");
}

absl::Status PrepareStaging(const fs::path& out_dir, const GenerateOptions& options, fs::path* staging) {
  if (fs::exists(out_dir) && !options.overwrite) {
    return absl::AlreadyExistsError(absl::StrCat(out_dir.string(), " already exists; choose a new folder or pass --overwrite"));
  }
  const fs::path parent = fs::absolute(out_dir).parent_path();
  fs::create_directories(parent);
  *staging = parent / fmt::format(".{}.partial{}", out_dir.filename().string(), std::random_device()());
  fs::create_directories(*staging / "groundtruth");
  return absl::OkStatus();
}

absl::Status Publish(const fs::path& staging, const fs::path& out_dir) {
  std::error_code error;
  fs::remove_all(staging / ".work", error);
  if (fs::exists(out_dir)) fs::remove_all(out_dir, error);
  fs::rename(staging, out_dir, error);
  if (error) return absl::InternalError(absl::StrCat("renaming into ", out_dir.string(), ": ", error.message()));
  return absl::OkStatus();
}

absl::Status GenerateInto(const SimConfig& config, const fs::path& staging, const Progress& progress) {
  A3D_ASSIGN_OR_RETURN(const SimScene scene, BuildShopScene(config.shop));
  A3D_ASSIGN_OR_RETURN(std::unique_ptr<Renderer> renderer, Renderer::Create(scene));
  A3D_ASSIGN_OR_RETURN(std::unique_ptr<RaycastScene> raycast, RaycastScene::Create(scene.mesh.vertices, scene.mesh.faces));
  Context ctx{config, scene, *renderer, *raycast, staging, progress, std::vector<uint8_t>(scene.mesh.faces.size(), 0)};
  A3D_ASSIGN_OR_RETURN(const ScanResult scan, WriteScan(ctx));
  AoiStats aoi;
  std::vector<EtgResult> participants;
  for (int p = 0; p < config.etg.participants; ++p) {
    A3D_ASSIGN_OR_RETURN(EtgResult result, WriteParticipant(ctx, p));
    aoi.participants[result.name] = result.aoi;
    participants.push_back(std::move(result));
    progress.Report(0.6 + 0.35 * (p + 1) / config.etg.participants, "ETG recordings");
  }
  const fs::path truth = staging / "groundtruth";
  A3D_RETURN_IF_ERROR(WriteSceneTruth(ctx));
  A3D_RETURN_IF_ERROR(WriteFileAtomically(truth / "scan_trajectory.txt", FormatTumTrajectory(scan.rgb_poses)));
  A3D_RETURN_IF_ERROR(WriteFileAtomically(truth / "hd_trajectory.txt", FormatTumTrajectory(scan.hd_poses)));
  A3D_RETURN_IF_ERROR(WriteRoi2d(ctx, scan));
  A3D_RETURN_IF_ERROR(WriteAoiStatsJson(aoi, truth / "aoi_stats.json"));
  A3D_RETURN_IF_ERROR(WriteReferences(ctx));
  std::vector<std::vector<TimedPose>> paths;
  for (const EtgResult& p : participants) paths.push_back(p.frame_poses);
  A3D_RETURN_IF_ERROR(WritePreviews(scene, scan.rgb_poses, paths, scan.preview_colour, scan.preview_depth,
                                    participants.empty() ? cv::Mat() : participants.front().preview, staging / "preview"));
  A3D_RETURN_IF_ERROR(WriteFileAtomically(staging / "config.json", ConfigToJson(config).dump(2) + "\n"));
  progress.Report(1.0, "done");
  return absl::OkStatus();
}

}  // namespace

absl::Status GenerateCapture(const SimConfig& config, const fs::path& out_dir, const GenerateOptions& options,
                             const Progress& progress) {
  A3D_RETURN_IF_ERROR(config.Validate());
  fs::path staging;
  A3D_RETURN_IF_ERROR(PrepareStaging(out_dir, options, &staging));
  absl::Status status = GenerateInto(config, staging, progress);
  if (status.ok()) status = Publish(staging, out_dir);
  if (!status.ok()) {
    std::error_code ignored;
    fs::remove_all(staging, ignored);
  }
  return status;
}

}  // namespace a3d::sim
