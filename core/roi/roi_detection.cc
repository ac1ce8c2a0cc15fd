#include "core/roi/roi_detection.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <utility>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/flann.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "core/roi/light_fit.h"

namespace a3d::roi {
namespace {

constexpr double kPi = 3.14159265358979323846;
// Reference keypoints closer than this (pixels of the scaled reference) are one place.
constexpr float kSamePlacePx = 4.0f;
// Look-alike contest: pixels where two references differ by at least this (summed over RGB)
// decide, when there are enough of them in view.
constexpr int kDifferingPixelLevels = 60;
constexpr int kMinDifferingPixels = 20;

cv::Mat ToCvRgb(const features::RgbImage& image) {
  return cv::Mat(image.height, image.width, CV_8UC3, const_cast<uint8_t*>(image.rgb.data()));
}

features::GrayImage ToGray(const cv::Mat& rgb) {
  cv::Mat gray;
  cv::cvtColor(rgb, gray, cv::COLOR_RGB2GRAY);
  features::GrayImage out;
  out.width = gray.cols;
  out.height = gray.rows;
  out.pixels.assign(gray.data, gray.data + gray.total());
  return out;
}

features::SiftOptions SiftFor(int max_features, const RoiDetectorOptions& options) {
  features::SiftOptions sift;
  sift.max_features = max_features;
  sift.contrast_threshold = options.contrast_threshold;
  return sift;
}

cv::Mat DescriptorsAsFloat(const features::Descriptors& descriptors) {
  cv::Mat out(static_cast<int>(descriptors.rows()), 128, CV_32F);
  for (int r = 0; r < out.rows; ++r) {
    for (int c = 0; c < 128; ++c) out.at<float>(r, c) = descriptors(r, c);
  }
  return out;
}

cv::Matx33d ToCv(const Eigen::Matrix3d& m) {
  cv::Matx33d out;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) out(r, c) = m(r, c);
  return out;
}

Eigen::Matrix3d ToEigen(const cv::Mat& m) {
  Eigen::Matrix3d out;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) out(r, c) = m.at<double>(r, c);
  return out;
}

// The point H * p, nullopt-like (false) when it lands at or behind the line at infinity.
bool Apply(const Eigen::Matrix3d& h, const Eigen::Vector2d& p, Eigen::Vector2d* out) {
  const Eigen::Vector3d q = h * p.homogeneous();
  if (!(q.z() > 1e-12)) return false;
  *out = q.hnormalized();
  return std::isfinite(out->x()) && std::isfinite(out->y());
}

// The outer corners of a w x h image in pixel-centre coordinates.
std::array<Eigen::Vector2d, 4> OuterCorners(int width, int height) {
  return {Eigen::Vector2d(-0.5, -0.5), Eigen::Vector2d(width - 0.5, -0.5),
          Eigen::Vector2d(width - 0.5, height - 0.5), Eigen::Vector2d(-0.5, height - 0.5)};
}

bool CornersInFrame(const Eigen::Matrix3d& frame_from_reference, int reference_width,
                    int reference_height, std::array<Eigen::Vector2d, 4>* corners) {
  const auto outer = OuterCorners(reference_width, reference_height);
  for (int i = 0; i < 4; ++i) {
    if (!Apply(frame_from_reference, outer[i], &(*corners)[i])) return false;
  }
  return true;
}

double Cross(const Eigen::Vector2d& a, const Eigen::Vector2d& b) { return a.x() * b.y() - a.y() * b.x(); }

double QuadArea(const std::array<Eigen::Vector2d, 4>& c) {
  double twice = 0;
  for (int i = 0; i < 4; ++i) twice += Cross(c[i], c[(i + 1) % 4]);
  return 0.5 * std::abs(twice);
}

std::vector<cv::Point2f> ToCvPolygon(const std::vector<Eigen::Vector2d>& polygon) {
  std::vector<cv::Point2f> out;
  for (const Eigen::Vector2d& p : polygon) out.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()));
  return out;
}

double ConvexArea(const std::vector<cv::Point2f>& polygon) {
  return polygon.size() < 3 ? 0.0 : std::abs(cv::contourArea(polygon));
}


// The reference's outer corners in the frame -> its outline clipped to the frame rectangle
// [-0.5, width - 0.5] x [-0.5, height - 0.5]. Both in the camera's pixel coordinates (pixel
// (c, r) spans c +- 0.5, r +- 0.5), as a3d-sim's roi2d.csv.
std::vector<Eigen::Vector2d> ClippedPolygon(const std::array<Eigen::Vector2d, 4>& corners_centre,
                                            int frame_width, int frame_height) {
  std::vector<cv::Point2f> quad;
  for (const Eigen::Vector2d& c : corners_centre) quad.emplace_back(c.x(), c.y());
  if (cv::contourArea(quad, true) < 0) std::reverse(quad.begin(), quad.end());
  const float right = static_cast<float>(frame_width) - 0.5f, bottom = static_cast<float>(frame_height) - 0.5f;
  const std::vector<cv::Point2f> frame_rect = {{-0.5f, -0.5f}, {right, -0.5f}, {right, bottom}, {-0.5f, bottom}};
  std::vector<cv::Point2f> clipped;
  cv::intersectConvexConvex(quad, frame_rect, clipped, true);
  std::vector<Eigen::Vector2d> out;
  for (const cv::Point2f& p : clipped) out.emplace_back(p.x, p.y);
  return out;
}

// Pearson correlation of the reference's and the warped frame's RGB values inside the mask:
// one gain and offset for all channels, so lighting is absorbed but a hue shift is not.
double AppearanceScore(const cv::Mat& reference_rgb, const cv::Mat& warped_rgb, const cv::Mat& mask) {
  const RgbPairSums s = SumRgbPairs(reference_rgb, warped_rgb, mask, /*min_mask=*/255);
  if (s.n < 30) return 0.0;
  const double cov = s.suv - s.su * s.sv / s.n;
  const double var_a = s.suu - s.su * s.su / s.n, var_b = s.svv - s.sv * s.sv / s.n;
  if (var_a <= 1e-9 || var_b <= 1e-9) return 0.0;
  return std::clamp(cov / std::sqrt(var_a * var_b), 0.0, 1.0);
}

struct PreparedReference {
  cv::Mat rgb;             // scaled to reference_size_px on the longer side
  cv::Mat appearance_rgb;  // scaled to appearance_size_px on the longer side
  double appearance_scale = 1;  // appearance px per scaled-reference px
  // original px (pixel centres) -> scaled px: scaled = s * (orig + 0.5) - 0.5
  Eigen::Matrix3d scaled_from_original = Eigen::Matrix3d::Identity();
  std::vector<Eigen::Vector2f> keypoints_px;  // in the scaled reference
};

struct Match {
  int frame_keypoint = 0;
  int reference_keypoint = 0;
};

}  // namespace

absl::Status RoiDetectorOptions::Validate() const {
  auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  if (reference_size_px < 32) return absl::InvalidArgumentError(absl::StrCat("reference_size_px must be at least 32, got ", reference_size_px));
  if (reference_max_features < 10 || frame_max_features < 10)
    return absl::InvalidArgumentError("reference_max_features and frame_max_features must be at least 10");
  if (!positive(contrast_threshold)) return absl::InvalidArgumentError("contrast_threshold must be positive");
  if (neighbours < 2 || neighbours > 64) return absl::InvalidArgumentError(absl::StrCat("neighbours must be in [2, 64], got ", neighbours));
  if (!(ratio > 0 && ratio <= 1)) return absl::InvalidArgumentError(absl::StrCat("ratio must be in (0, 1], got ", ratio));
  if (!positive(ransac_threshold_px)) return absl::InvalidArgumentError("ransac_threshold_px must be positive");
  if (min_inliers < 4) return absl::InvalidArgumentError(absl::StrCat("min_inliers must be at least 4, got ", min_inliers));
  if (!(min_inlier_share >= 0 && min_inlier_share <= 1)) return absl::InvalidArgumentError("min_inlier_share must be in [0, 1]");
  if (max_instances_per_reference < 1) return absl::InvalidArgumentError("max_instances_per_reference must be at least 1");
  if (!(min_area_px >= 0)) return absl::InvalidArgumentError("min_area_px must be non-negative");
  if (!(max_area_fraction > 0 && max_area_fraction <= 1)) return absl::InvalidArgumentError("max_area_fraction must be in (0, 1]");
  if (!(min_angle_deg > 0 && min_angle_deg < 90 && max_angle_deg > 90 && max_angle_deg < 180))
    return absl::InvalidArgumentError("min_angle_deg must be in (0, 90) and max_angle_deg in (90, 180)");
  if (!(max_aspect_change >= 1)) return absl::InvalidArgumentError("max_aspect_change must be at least 1");
  if (!(lookalike_iou > 0 && lookalike_iou < 1)) return absl::InvalidArgumentError("lookalike_iou must be in (0, 1)");
  if (simulated_tilts.empty() || simulated_tilts.front() != 1.0)
    return absl::InvalidArgumentError("simulated_tilts must start with 1 (the reference as given)");
  for (double t : simulated_tilts)
    if (!(t >= 1 && t <= 8)) return absl::InvalidArgumentError(absl::StrCat("simulated_tilts must be in [1, 8], got ", t));
  if (!(lookalike_min_relative_margin >= 0 && lookalike_min_relative_margin < 1))
    return absl::InvalidArgumentError("lookalike_min_relative_margin must be in [0, 1)");
  if (!(lookalike_min_margin >= 0 && lookalike_min_margin < 1))
    return absl::InvalidArgumentError("lookalike_min_margin must be in [0, 1)");
  if (appearance_size_px < 16) return absl::InvalidArgumentError("appearance_size_px must be at least 16");
  if (!(temporal_window_s >= 0) || !std::isfinite(temporal_window_s)) return absl::InvalidArgumentError("temporal_window_s must be non-negative");
  if (!(temporal_support_window_s >= 0 && temporal_support_window_s <= temporal_window_s))
    return absl::InvalidArgumentError("temporal_support_window_s must be in [0, temporal_window_s]");
  if (!positive(temporal_max_corner_error)) return absl::InvalidArgumentError("temporal_max_corner_error must be positive");
  return absl::OkStatus();
}

absl::StatusOr<std::vector<RoiReference>> LoadRoiReferences(const std::vector<RoiDefinition>& definitions) {
  std::vector<RoiReference> out;
  for (const RoiDefinition& d : definitions) {
    for (const RoiDefinitionPart& part : d.parts) {
      absl::StatusOr<features::RgbImage> image = features::ReadRgbImage(part.image);
      if (!image.ok())
        return absl::InvalidArgumentError(
            absl::StrCat("ROI ", d.id, " '", d.name, "' part ", part.part, ": ", image.status().message()));
      out.push_back({d.id, part.part, d.name, *std::move(image)});
    }
  }
  return out;
}

const char* RejectionReasonName(RejectionReason reason) {
  switch (reason) {
    case RejectionReason::kNone: return "";
    case RejectionReason::kPolygon: return "polygon";
    case RejectionReason::kLookalike: return "lookalike";
    case RejectionReason::kTemporal: return "temporal";
  }
  return "";
}

RejectionReason CheckPolygon(const Eigen::Matrix3d& frame_from_reference, int reference_width,
                             int reference_height, int frame_width, int frame_height,
                             const RoiDetectorOptions& options) {
  std::array<Eigen::Vector2d, 4> c;
  if (!CornersInFrame(frame_from_reference, reference_width, reference_height, &c)) return RejectionReason::kPolygon;
  // Convex and consistently oriented: all cross products of consecutive sides share a sign.
  double sign = 0;
  for (int i = 0; i < 4; ++i) {
    const double z = Cross(c[(i + 1) % 4] - c[i], c[(i + 2) % 4] - c[(i + 1) % 4]);
    if (z == 0 || (sign != 0 && (z > 0) != (sign > 0))) return RejectionReason::kPolygon;
    sign = z;
  }
  const double area = QuadArea(c);
  if (area < options.min_area_px || area > options.max_area_fraction * frame_width * frame_height)
    return RejectionReason::kPolygon;
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector2d a = c[(i + 3) % 4] - c[i], b = c[(i + 1) % 4] - c[i];
    const double angle = std::atan2(std::abs(Cross(a, b)), a.dot(b)) * 180.0 / kPi;
    if (angle < options.min_angle_deg || angle > options.max_angle_deg) return RejectionReason::kPolygon;
  }
  const double width = 0.5 * ((c[1] - c[0]).norm() + (c[2] - c[3]).norm());
  const double height = 0.5 * ((c[3] - c[0]).norm() + (c[2] - c[1]).norm());
  const double aspect_change = (width / height) / (static_cast<double>(reference_width) / reference_height);
  if (!(aspect_change <= options.max_aspect_change && aspect_change >= 1.0 / options.max_aspect_change))
    return RejectionReason::kPolygon;
  return RejectionReason::kNone;
}

struct RoiDetector::Impl {
  RoiDetectorOptions options;
  std::vector<RoiReference> references;
  std::vector<PreparedReference> prepared;
  cv::Mat index_descriptors;             // all references' descriptors, CV_32F
  std::vector<int> descriptor_reference;  // reference of each index row
  std::vector<int> descriptor_keypoint;   // keypoint within its reference
  std::unique_ptr<cv::flann::Index> index;
  std::vector<std::string> skipped;

  std::vector<std::vector<Match>> MatchPerReference(const features::FrameFeatures& frame) const;
  void FindInstances(int reference, std::vector<Match> matches, const features::FrameFeatures& frame,
                     int frame_width, int frame_height, std::vector<RoiDetection>* out) const;
  double Score(const RoiDetection& detection, const cv::Mat& frame_rgb) const;
  void WarpIntoReference(const RoiDetection& detection, const cv::Mat& frame_rgb, cv::Mat* warped, cv::Mat* mask) const;
  // +1 when a's reference explains the frame at the place better than b's, -1 when b's does,
  // 0 when the colours cannot tell them apart.
  int Contest(const RoiDetection& a, const RoiDetection& b, const cv::Mat& frame_rgb) const;
};

RoiDetector::RoiDetector(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
RoiDetector::~RoiDetector() = default;
const std::vector<RoiReference>& RoiDetector::references() const { return impl_->references; }
const RoiDetectorOptions& RoiDetector::options() const { return impl_->options; }
const std::vector<std::string>& RoiDetector::skipped_references() const { return impl_->skipped; }

absl::StatusOr<std::unique_ptr<RoiDetector>> RoiDetector::Create(std::vector<RoiReference> references,
                                                                 const RoiDetectorOptions& options) {
  if (absl::Status status = options.Validate(); !status.ok()) return status;
  if (references.empty()) return absl::InvalidArgumentError("no reference images: nothing to detect");
  auto impl = std::make_unique<Impl>();
  impl->options = options;
  std::set<std::pair<int, int>> seen;
  std::vector<cv::Mat> descriptor_blocks;
  for (size_t i = 0; i < references.size(); ++i) {
    const RoiReference& ref = references[i];
    const std::string what = absl::StrCat("reference '", ref.name, "' (ROI ", ref.roi_id, ", part ", ref.part, ")");
    if (!seen.insert({ref.roi_id, ref.part}).second)
      return absl::InvalidArgumentError(absl::StrCat(what, ": the same ROI and part twice"));
    if (ref.image.width < 16 || ref.image.height < 16 ||
        ref.image.rgb.size() != static_cast<size_t>(ref.image.width) * ref.image.height * 3)
      return absl::InvalidArgumentError(absl::StrCat(what, ": the image is empty, smaller than 16x16 or inconsistent"));
    PreparedReference prepared;
    const double scale = static_cast<double>(options.reference_size_px) / std::max(ref.image.width, ref.image.height);
    cv::resize(ToCvRgb(ref.image), prepared.rgb, cv::Size(), scale, scale, scale < 1 ? cv::INTER_AREA : cv::INTER_CUBIC);
    prepared.scaled_from_original << scale, 0, 0.5 * scale - 0.5, 0, scale, 0.5 * scale - 0.5, 0, 0, 1;
    prepared.appearance_scale =
        static_cast<double>(options.appearance_size_px) / std::max(prepared.rgb.cols, prepared.rgb.rows);
    cv::resize(prepared.rgb, prepared.appearance_rgb,
               cv::Size(std::max(1, static_cast<int>(std::lround(prepared.rgb.cols * prepared.appearance_scale))),
                        std::max(1, static_cast<int>(std::lround(prepared.rgb.rows * prepared.appearance_scale)))),
               0, 0, cv::INTER_AREA);
    // Affine simulation (as ASIFT): the reference also as seen from the side, compressed
    // horizontally by each tilt, because shelves are scanned walking along them and SIFT
    // alone stops matching beyond about 50 degrees.
    const features::GrayImage gray = ToGray(prepared.rgb);
    for (const double tilt : options.simulated_tilts) {
      features::GrayImage view = gray;
      if (tilt > 1) {
        cv::Mat src(gray.height, gray.width, CV_8U, const_cast<uint8_t*>(gray.pixels.data())), blurred, squeezed;
        cv::GaussianBlur(src, blurred, cv::Size(0, 0), 0.8 * std::sqrt(tilt * tilt - 1), 0.01);
        cv::resize(blurred, squeezed, cv::Size(std::max(1, static_cast<int>(std::lround(gray.width / tilt))), gray.height),
                   0, 0, cv::INTER_LINEAR);
        view.width = squeezed.cols;
        view.pixels.assign(squeezed.data, squeezed.data + squeezed.total());
      }
      const double x_scale = static_cast<double>(gray.width) / view.width;
      absl::StatusOr<features::FrameFeatures> f =
          features::ExtractSift(view, nullptr, SiftFor(options.reference_max_features, options));
      if (!f.ok()) return absl::InvalidArgumentError(absl::StrCat(what, ": ", f.status().message()));
      if (tilt == 1 && f->keypoints.size() < static_cast<size_t>(options.min_inliers)) {
        const std::string problem = absl::StrCat(what, ": only ", f->keypoints.size(),
                                                 " SIFT features, too few to find it (at least ", options.min_inliers,
                                                 " needed); use an image with more texture");
        if (!options.skip_featureless_references) return absl::InvalidArgumentError(problem);
        impl->skipped.push_back(problem);  // kept in the list, never matched
        break;
      }
      for (size_t k = 0; k < f->keypoints.size(); ++k) {
        const Eigen::Vector2f p = f->keypoints[k].pixel;
        impl->descriptor_reference.push_back(static_cast<int>(i));
        impl->descriptor_keypoint.push_back(static_cast<int>(prepared.keypoints_px.size()));
        prepared.keypoints_px.emplace_back(static_cast<float>((p.x() + 0.5) * x_scale - 0.5), p.y());
      }
      descriptor_blocks.push_back(DescriptorsAsFloat(f->descriptors));
    }
    impl->prepared.push_back(std::move(prepared));
  }
  if (descriptor_blocks.empty())
    return absl::InvalidArgumentError(absl::StrCat("no reference image has enough SIFT features to be found: ",
                                                   impl->skipped.front()));
  cv::vconcat(descriptor_blocks, impl->index_descriptors);
  try {
    impl->index = std::make_unique<cv::flann::Index>(impl->index_descriptors, cv::flann::KDTreeIndexParams(4));
  } catch (const cv::Exception& e) {
    return absl::InternalError(absl::StrCat("building the FLANN index failed: ", e.what()));
  }
  impl->references = std::move(references);
  return std::unique_ptr<RoiDetector>(new RoiDetector(std::move(impl)));
}

std::vector<std::vector<Match>> RoiDetector::Impl::MatchPerReference(const features::FrameFeatures& frame) const {
  std::vector<std::vector<Match>> per_reference(references.size());
  if (frame.keypoints.empty()) return per_reference;
  const cv::Mat query = DescriptorsAsFloat(frame.descriptors);
  const int k = std::min<int>(options.neighbours, index_descriptors.rows);
  cv::Mat indices, dists;
  index->knnSearch(query, indices, dists, k, cv::flann::SearchParams(64));
  const double ratio_squared = options.ratio * options.ratio;  // FLANN returns squared L2
  for (int q = 0; q < query.rows; ++q) {
    // For each reference among the neighbours: its nearest and its second nearest (or, when
    // only one of its descriptors is among them, the k-th neighbour, a lower bound of it).
    // The second nearest must be another place of the reference: the simulated tilts give
    // the same place several descriptors.
    std::map<int, std::pair<int, double>> best;  // reference -> (index row, distance)
    std::map<int, double> second;
    for (int j = 0; j < k; ++j) {
      const int row = indices.at<int>(q, j);
      if (row < 0) continue;
      const int r = descriptor_reference[row];
      const double d = dists.at<float>(q, j);
      const auto b = best.find(r);
      if (b == best.end()) {
        best[r] = {row, d};
      } else if (!second.count(r)) {
        const std::vector<Eigen::Vector2f>& kp = prepared[r].keypoints_px;
        if ((kp[descriptor_keypoint[row]] - kp[descriptor_keypoint[b->second.first]]).norm() > kSamePlacePx)
          second[r] = d;
      }
    }
    const double kth = dists.at<float>(q, k - 1);
    for (const auto& [r, nearest] : best) {
      const auto s = second.find(r);
      const double d2 = s != second.end() ? s->second : kth;
      if (nearest.second < ratio_squared * d2) per_reference[r].push_back({q, descriptor_keypoint[nearest.first]});
    }
  }
  return per_reference;
}

void RoiDetector::Impl::FindInstances(int reference, std::vector<Match> matches,
                                      const features::FrameFeatures& frame, int frame_width, int frame_height,
                                      std::vector<RoiDetection>* out) const {
  const PreparedReference& prepared = this->prepared[reference];
  for (int instance = 0; instance < options.max_instances_per_reference; ++instance) {
    if (matches.size() < static_cast<size_t>(options.min_inliers)) return;
    std::vector<cv::Point2f> from, to;
    for (const Match& m : matches) {
      const Eigen::Vector2f& a = prepared.keypoints_px[m.reference_keypoint];
      const Eigen::Vector2f& b = frame.keypoints[m.frame_keypoint].pixel;
      from.emplace_back(a.x(), a.y());
      to.emplace_back(b.x(), b.y());
    }
    cv::Mat mask;
    cv::Mat h;
    try {
      h = cv::findHomography(from, to, cv::RANSAC, options.ransac_threshold_px, mask, 2000, 0.995);
    } catch (const cv::Exception&) {
      return;
    }
    if (h.empty()) return;
    const int inliers = cv::countNonZero(mask);
    if (inliers < options.min_inliers || inliers < options.min_inlier_share * matches.size()) return;
    RoiDetection detection;
    detection.roi_id = references[reference].roi_id;
    detection.part = references[reference].part;
    detection.reference_index = reference;
    detection.inliers = inliers;
    detection.reference_width = references[reference].image.width;
    detection.reference_height = references[reference].image.height;
    const Eigen::Matrix3d frame_from_scaled = ToEigen(h);
    detection.frame_from_reference = frame_from_scaled * prepared.scaled_from_original;
    detection.rejection = CheckPolygon(frame_from_scaled, prepared.rgb.cols, prepared.rgb.rows, frame_width,
                                       frame_height, options);
    std::array<Eigen::Vector2d, 4> corners;
    if (CornersInFrame(frame_from_scaled, prepared.rgb.cols, prepared.rgb.rows, &corners)) {
      detection.polygon_px = ClippedPolygon(corners, frame_width, frame_height);
    }
    if (detection.polygon_px.size() < 3) detection.rejection = RejectionReason::kPolygon;
    // This instance's matches: its inliers and every match inside its outline (outliers of
    // the same package); the rest may be another instance of the same reference.
    std::vector<Match> rest;
    const std::vector<cv::Point2f> outline = ToCvPolygon(detection.polygon_px);
    for (size_t i = 0; i < matches.size(); ++i) {
      if (mask.at<uint8_t>(static_cast<int>(i))) continue;
      if (outline.size() >= 3 && cv::pointPolygonTest(outline, to[i], false) >= 0)
        continue;
      rest.push_back(matches[i]);
    }
    out->push_back(std::move(detection));
    matches = std::move(rest);
  }
}

// The frame seen through the detection: appearance px -> scaled reference px -> original
// reference px -> frame px, sampled at the appearance size; mask 255 where it fell in the frame.
void RoiDetector::Impl::WarpIntoReference(const RoiDetection& detection, const cv::Mat& frame_rgb, cv::Mat* warped,
                                          cv::Mat* mask) const {
  const PreparedReference& prepared = this->prepared[detection.reference_index];
  const double s = prepared.appearance_scale;
  Eigen::Matrix3d appearance_from_scaled;
  appearance_from_scaled << s, 0, 0.5 * s - 0.5, 0, s, 0.5 * s - 0.5, 0, 0, 1;
  const Eigen::Matrix3d frame_from_appearance =
      detection.frame_from_reference * prepared.scaled_from_original.inverse() * appearance_from_scaled.inverse();
  const cv::Size size(prepared.appearance_rgb.cols, prepared.appearance_rgb.rows);
  cv::warpPerspective(frame_rgb, *warped, ToCv(frame_from_appearance), size, cv::INTER_AREA | cv::WARP_INVERSE_MAP,
                      cv::BORDER_CONSTANT);
  cv::Mat ones(frame_rgb.rows, frame_rgb.cols, CV_8U, cv::Scalar(255));
  cv::warpPerspective(ones, *mask, ToCv(frame_from_appearance), size, cv::INTER_NEAREST | cv::WARP_INVERSE_MAP,
                      cv::BORDER_CONSTANT, cv::Scalar(0));
}

int RoiDetector::Impl::Contest(const RoiDetection& a, const RoiDetection& b, const cv::Mat& frame_rgb) const {
  const cv::Mat& ref_a = prepared[a.reference_index].appearance_rgb;
  const cv::Mat& ref_b = prepared[b.reference_index].appearance_rgb;
  if (ref_a.size() != ref_b.size()) {
    // Different designs: the global agreement decides.
    if (std::abs(a.score - b.score) < options.lookalike_min_margin) return 0;
    return a.score > b.score ? 1 : -1;
  }
  // Same size (a look-alike derived from one design): the frame, warped by the better
  // supported homography, is compared with both only where the two references differ, after
  // one gain and offset each for the light.
  cv::Mat warped, mask;
  WarpIntoReference(a.inliers >= b.inliers ? a : b, frame_rgb, &warped, &mask);
  const LightFit light_a = FitLight(ref_a, warped, mask), light_b = FitLight(ref_b, warped, mask);
  double error_a = 0, error_b = 0;
  int differing = 0;
  for (int y = 0; y < ref_a.rows; ++y)
    for (int x = 0; x < ref_a.cols; ++x) {
      if (mask.at<uint8_t>(y, x) < 255) continue;
      const cv::Vec3b pa = ref_a.at<cv::Vec3b>(y, x), pb = ref_b.at<cv::Vec3b>(y, x), pw = warped.at<cv::Vec3b>(y, x);
      int difference = 0;
      for (int c = 0; c < 3; ++c) difference += std::abs(pa[c] - pb[c]);
      if (difference < kDifferingPixelLevels) continue;
      ++differing;
      for (int c = 0; c < 3; ++c) {
        error_a += std::abs(light_a.gain * pa[c] + light_a.offset - pw[c]);
        error_b += std::abs(light_b.gain * pb[c] + light_b.offset - pw[c]);
      }
    }
  if (differing < kMinDifferingPixels) return 0;  // what tells them apart is not in view
  if (error_a < (1 - options.lookalike_min_relative_margin) * error_b) return 1;
  if (error_b < (1 - options.lookalike_min_relative_margin) * error_a) return -1;
  return 0;
}

double RoiDetector::Impl::Score(const RoiDetection& detection, const cv::Mat& frame_rgb) const {
  cv::Mat warped, mask;
  WarpIntoReference(detection, frame_rgb, &warped, &mask);
  return AppearanceScore(prepared[detection.reference_index].appearance_rgb, warped, mask);
}

absl::StatusOr<FrameDetections> RoiDetector::Detect(const features::RgbImage& frame, int64_t frame_index,
                                                    int64_t timestamp_ns) const {
  if (frame.width <= 0 || frame.height <= 0 ||
      frame.rgb.size() != static_cast<size_t>(frame.width) * frame.height * 3)
    return absl::InvalidArgumentError(absl::StrCat("frame ", frame_index, ": empty or inconsistent image (",
                                                   frame.width, "x", frame.height, ")"));
  const Impl& impl = *impl_;
  const cv::Mat rgb = ToCvRgb(frame);
  FrameDetections out;
  out.frame_index = frame_index;
  out.timestamp_ns = timestamp_ns;
  absl::StatusOr<features::FrameFeatures> f =
      features::ExtractSift(ToGray(rgb), nullptr, SiftFor(impl.options.frame_max_features, impl.options));
  if (!f.ok()) return f.status();
  out.features = *std::move(f);
  std::vector<std::vector<Match>> matches = impl.MatchPerReference(out.features);
  for (size_t r = 0; r < matches.size(); ++r) {
    impl.FindInstances(static_cast<int>(r), std::move(matches[r]), out.features, frame.width, frame.height,
                       &out.detections);
  }
  // The look-alike contest: best appearance first; a detection overlapping a kept one of
  // another reference loses.
  for (RoiDetection& d : out.detections) {
    if (d.rejection == RejectionReason::kNone) d.score = impl.Score(d, rgb);
  }
  std::vector<size_t> order;
  for (size_t i = 0; i < out.detections.size(); ++i) {
    if (out.detections[i].rejection == RejectionReason::kNone) order.push_back(i);
  }
  // Best supported first; a candidate overlapping a kept one of another reference contests
  // the place, and the winner keeps it.
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    const RoiDetection &da = out.detections[a], &db = out.detections[b];
    return da.inliers != db.inliers ? da.inliers > db.inliers : da.score > db.score;
  });
  std::vector<size_t> kept;
  std::vector<bool> undecided(out.detections.size(), false);
  for (size_t i : order) {
    RoiDetection& d = out.detections[i];
    for (size_t& k : kept) {
      RoiDetection& holder = out.detections[k];
      if (ConvexPolygonIou(d.polygon_px, holder.polygon_px) <= impl.options.lookalike_iou) continue;
      const int verdict = d.roi_id == holder.roi_id && d.part == holder.part ? 1 : impl.Contest(holder, d, rgb);
      if (verdict < 0) {
        holder.rejection = RejectionReason::kLookalike;
        undecided[i] = undecided[k];
        k = i;  // d holds the place now
      } else {
        d.rejection = RejectionReason::kLookalike;
        // Colours that cannot tell the two apart (what differs is out of view or occluded):
        // neither is reported rather than a guess.
        if (verdict == 0) undecided[k] = true;
      }
      break;
    }
    if (d.rejection == RejectionReason::kNone && std::find(kept.begin(), kept.end(), i) == kept.end()) kept.push_back(i);
  }
  for (size_t k : kept) {
    if (undecided[k]) out.detections[k].rejection = RejectionReason::kLookalike;
  }
  return out;
}

namespace {

// Indices of the frame's keypoints inside a polygon (pixel-corner coordinates), the polygon
// grown about its centroid by `grow`.
std::vector<int> KeypointsInside(const features::FrameFeatures& f, const std::vector<Eigen::Vector2d>& polygon,
                                 double grow) {
  Eigen::Vector2d centroid = Eigen::Vector2d::Zero();
  for (const Eigen::Vector2d& p : polygon) centroid += p;
  centroid /= static_cast<double>(polygon.size());
  std::vector<cv::Point2f> grown;
  for (const Eigen::Vector2d& p : polygon) {
    const Eigen::Vector2d q = centroid + grow * (p - centroid);
    grown.emplace_back(q.x(), q.y());
  }
  std::vector<int> out;
  for (size_t i = 0; i < f.keypoints.size(); ++i) {
    const Eigen::Vector2f& p = f.keypoints[i].pixel;
    if (cv::pointPolygonTest(grown, cv::Point2f(p.x(), p.y()), false) >= 0) out.push_back(static_cast<int>(i));
  }
  return out;
}

features::Descriptors Rows(const features::Descriptors& all, const std::vector<int>& rows) {
  features::Descriptors out(rows.size(), 128);
  for (size_t i = 0; i < rows.size(); ++i) out.row(i) = all.row(rows[i]);
  return out;
}

enum class Evidence { kNone, kConfirms, kContradicts };

// Whether detection b (frame j) is where the image motion from frame i puts detection a:
// the region's own homography frame i -> frame j, from the keypoints in and around the two
// outlines, must carry a's reference corners onto b's.
Evidence Compare(const FrameDetections& fi, const RoiDetection& a, const FrameDetections& fj, const RoiDetection& b,
                 const RoiDetectorOptions& options) {
  const std::vector<int> in_a = KeypointsInside(fi.features, a.polygon_px, 1.0);
  const std::vector<int> in_b = KeypointsInside(fj.features, b.polygon_px, 1.3);
  if (in_a.size() < 8 || in_b.size() < 8) return Evidence::kNone;
  const std::vector<features::DescriptorMatch> matches =
      features::MatchDescriptors(Rows(fi.features.descriptors, in_a), Rows(fj.features.descriptors, in_b), 0.8);
  if (matches.size() < 8) return Evidence::kNone;
  std::vector<cv::Point2f> from, to;
  for (const features::DescriptorMatch& m : matches) {
    const Eigen::Vector2f& p = fi.features.keypoints[in_a[m.query]].pixel;
    const Eigen::Vector2f& q = fj.features.keypoints[in_b[m.train]].pixel;
    from.emplace_back(p.x(), p.y());
    to.emplace_back(q.x(), q.y());
  }
  cv::Mat mask;
  const cv::Mat h = cv::findHomography(from, to, cv::RANSAC, options.ransac_threshold_px, mask, 1000, 0.995);
  if (h.empty() || cv::countNonZero(mask) < 8) return Evidence::kNone;
  const Eigen::Matrix3d j_from_i = ToEigen(h);
  // The reference's corners through a's homography and the motion, against b's.
  std::array<Eigen::Vector2d, 4> corners_a, corners_b;
  if (!CornersInFrame(j_from_i * a.frame_from_reference, a.reference_width, a.reference_height, &corners_a) ||
      !CornersInFrame(b.frame_from_reference, b.reference_width, b.reference_height, &corners_b))
    return Evidence::kNone;
  const double diagonal = std::max((corners_b[2] - corners_b[0]).norm(), (corners_b[3] - corners_b[1]).norm());
  double worst = 0;
  for (int c = 0; c < 4; ++c) worst = std::max(worst, (corners_a[c] - corners_b[c]).norm());
  return worst <= options.temporal_max_corner_error * diagonal ? Evidence::kConfirms : Evidence::kContradicts;
}

}  // namespace

void FilterTemporally(const RoiDetectorOptions& options, std::vector<FrameDetections>* frames, size_t begin,
                      size_t end) {
  const int64_t window_ns = static_cast<int64_t>(std::llround(options.temporal_window_s * 1e9));
  const int64_t support_window_ns = static_cast<int64_t>(std::llround(options.temporal_support_window_s * 1e9));
  end = std::min(end, frames->size());
  // A detection the temporal filter dropped still counts as a neighbour's candidate, so the
  // decisions do not depend on the order in which frames are decided.
  auto candidate = [](const RoiDetection& d) {
    return d.rejection == RejectionReason::kNone || d.rejection == RejectionReason::kTemporal;
  };
  std::vector<std::vector<RejectionReason>> decided(frames->size());
  for (size_t i = begin; i < end; ++i) {
    const FrameDetections& fi = (*frames)[i];
    decided[i].resize(fi.detections.size(), RejectionReason::kNone);
    for (size_t d = 0; d < fi.detections.size(); ++d) {
      const RoiDetection& a = fi.detections[d];
      decided[i][d] = a.rejection;
      if (!candidate(a)) continue;
      decided[i][d] = RejectionReason::kNone;
      bool close_frames = false, confirmed = false, contradicted = false;
      for (size_t j = 0; j < frames->size() && !confirmed; ++j) {
        const FrameDetections& fj = (*frames)[j];
        const int64_t apart_ns = std::abs(fj.timestamp_ns - fi.timestamp_ns);
        if (j == i || apart_ns > window_ns) continue;
        close_frames = close_frames || apart_ns <= support_window_ns;
        for (const RoiDetection& b : fj.detections) {
          if (!candidate(b) || b.roi_id != a.roi_id || b.part != a.part) continue;
          const Evidence evidence = Compare(fi, a, fj, b, options);
          if (evidence == Evidence::kConfirms) {
            confirmed = true;
            break;
          }
          // Another instance of the same ROI elsewhere in frame j says nothing about a.
          if (evidence == Evidence::kContradicts) contradicted = true;
        }
      }
      if (!confirmed && (contradicted || (options.require_temporal_support && close_frames)))
        decided[i][d] = RejectionReason::kTemporal;
    }
  }
  for (size_t i = begin; i < end; ++i) {
    for (size_t d = 0; d < (*frames)[i].detections.size(); ++d) (*frames)[i].detections[d].rejection = decided[i][d];
  }
}

double ConvexPolygonIou(const std::vector<Eigen::Vector2d>& a, const std::vector<Eigen::Vector2d>& b) {
  if (a.size() < 3 || b.size() < 3) return 0;
  std::vector<cv::Point2f> ca = ToCvPolygon(a), cb = ToCvPolygon(b);
  if (cv::contourArea(ca, true) < 0) std::reverse(ca.begin(), ca.end());
  if (cv::contourArea(cb, true) < 0) std::reverse(cb.begin(), cb.end());
  std::vector<cv::Point2f> intersection;
  const double inter = std::max(0.0f, cv::intersectConvexConvex(ca, cb, intersection, true));
  const double uni = ConvexArea(ca) + ConvexArea(cb) - inter;
  return uni > 0 ? inter / uni : 0.0;
}

}  // namespace a3d::roi
