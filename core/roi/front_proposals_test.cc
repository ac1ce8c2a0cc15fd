#include "core/roi/front_proposals.h"

#include <random>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "core/roi/placement_appearance.h"
#include "core/roi/test_textures.h"
#include "gtest/gtest.h"

namespace a3d::roi {
namespace {

// A rectangle at depth y, facing -y (towards a viewer at y < 0), x in [x0, x1], z in
// [z0, z1], as a grid of triangles with cells of `cell` metres (a fused mesh's triangles
// are voxel-sized).
void AddFront(double x0, double x1, double z0, double z1, double y, TriangleMesh* mesh, double cell = 0.01) {
  const int nx = std::max(1, static_cast<int>(std::lround((x1 - x0) / cell)));
  const int nz = std::max(1, static_cast<int>(std::lround((z1 - z0) / cell)));
  const int base = static_cast<int>(mesh->vertices.size());
  for (int k = 0; k <= nz; ++k) {
    for (int i = 0; i <= nx; ++i) {
      mesh->vertices.emplace_back(static_cast<float>(x0 + (x1 - x0) * i / nx), static_cast<float>(y),
                                  static_cast<float>(z0 + (z1 - z0) * k / nz));
    }
  }
  auto at = [&](int i, int k) { return base + k * (nx + 1) + i; };
  for (int k = 0; k < nz; ++k) {
    for (int i = 0; i < nx; ++i) {
      // (b - a) x (c - a) along -y: counter-clockwise seen from y < 0.
      mesh->faces.emplace_back(at(i, k), at(i + 1, k), at(i, k + 1));
      mesh->faces.emplace_back(at(i + 1, k), at(i + 1, k + 1), at(i, k + 1));
    }
  }
}

// Three package fronts on a shelf board at z = 0, in the plane y = 0, with 3 cm gaps that
// show the shelf's back 30 cm deeper; the board's edge, 2 cm high, 1 cm in front of them.
TriangleMesh Shelf() {
  TriangleMesh mesh;
  AddFront(0.00, 0.20, 0.0, 0.35, 0.0, &mesh);
  AddFront(0.23, 0.43, 0.0, 0.30, 0.0, &mesh);
  AddFront(0.46, 0.60, 0.0, 0.35, 0.0, &mesh);
  AddFront(-0.05, 0.65, 0.0, 0.45, 0.30, &mesh);  // the back
  AddFront(-0.05, 0.65, -0.02, 0.0, -0.01, &mesh);  // the board's edge
  return mesh;
}

TEST(FrontProposals, ThePackagesOfAShelfAreProposedWithTheirEdges) {
  FrontProposalStats stats;
  const auto proposals = ProposeFronts(Shelf(), Eigen::Vector3d(0, 0, 2), FrontProposalOptions(), &stats);
  ASSERT_TRUE(proposals.ok()) << proposals.status();
  ASSERT_EQ(proposals->size(), 3u);
  const double expected[3][4] = {{0.00, 0.20, 0.0, 0.35}, {0.23, 0.43, 0.0, 0.30}, {0.46, 0.60, 0.0, 0.35}};
  for (int i = 0; i < 3; ++i) {
    const FrontProposal& p = (*proposals)[i];
    const std::array<Eigen::Vector3d, 4> c = p.Corners();
    // Top-left seen from y < 0 is the smallest x at the top.
    EXPECT_NEAR(c[0].x(), expected[i][0], 0.011) << i;
    EXPECT_NEAR(c[1].x(), expected[i][1], 0.011) << i;
    // The board's edge below joins the plane (FrontProposalOptions::plane_tolerance_m).
    EXPECT_GE(c[2].z(), expected[i][2] - 0.025) << i;
    EXPECT_LE(c[2].z(), expected[i][2] + 0.006) << i;
    EXPECT_NEAR(c[0].z(), expected[i][3], 0.011) << i;
    EXPECT_NEAR(c[0].y(), 0.0, 0.011) << i;
    EXPECT_GT(p.right_world.x(), 0.99);
  }
  EXPECT_EQ(stats.planes, 2);  // the fronts with the board's edge, and the back
}

TEST(FrontProposals, FrontsWithoutAGapAreCutWhereTheTopSteps) {
  TriangleMesh mesh;
  AddFront(0.00, 0.25, 0.0, 0.40, 0.0, &mesh);
  AddFront(0.25, 0.50, 0.0, 0.30, 0.0, &mesh);
  const auto proposals = ProposeFronts(mesh, Eigen::Vector3d(0, 0, 1), FrontProposalOptions());
  ASSERT_TRUE(proposals.ok()) << proposals.status();
  // The two pieces and the two together (in case the cut was one too many).
  ASSERT_EQ(proposals->size(), 3u);
  EXPECT_NEAR((*proposals)[0].right_m - (*proposals)[0].left_m, 0.25, 0.025);
  EXPECT_NEAR((*proposals)[0].top_m - (*proposals)[0].bottom_m, 0.40, 0.015);
  EXPECT_NEAR((*proposals)[1].right_m - (*proposals)[1].left_m, 0.50, 0.015);
  EXPECT_NEAR((*proposals)[2].right_m - (*proposals)[2].left_m, 0.25, 0.025);
  EXPECT_NEAR((*proposals)[2].top_m - (*proposals)[2].bottom_m, 0.30, 0.015);
}

TEST(FrontProposals, BadOptionsAndAZeroUpAreNamed) {
  FrontProposalOptions options;
  options.cell_m = 0;
  EXPECT_NE(ProposeFronts(Shelf(), Eigen::Vector3d::UnitZ(), options).status().message().find("cell_m"),
            std::string::npos);
  EXPECT_NE(ProposeFronts(Shelf(), Eigen::Vector3d::Zero(), FrontProposalOptions()).status().message().find("up"),
            std::string::npos);
}

TEST(FrontProposals, MeanCameraUpIsMinusTheCamerasY) {
  // A camera looking along +y with its image's up along +z: camera -y = world +z.
  Eigen::Matrix3d r;
  r.col(0) = Eigen::Vector3d(1, 0, 0);
  r.col(1) = Eigen::Vector3d(0, 0, -1);
  r.col(2) = Eigen::Vector3d(0, 1, 0);
  const Rigid3d pose(Eigen::Quaterniond(r), Eigen::Vector3d(0, -1, 0.2));
  EXPECT_TRUE(MeanCameraUp({pose, pose}).isApprox(Eigen::Vector3d::UnitZ(), 1e-9));
  EXPECT_EQ(MeanCameraUp({}).norm(), 0);
}

features::GrayImage Texture(int width, int height, uint32_t seed) {
  return testing::BlurredBlobs(width, height, seed, 4.0);
}

// Three independent blurred channels, seeded.
features::RgbImage ColourTexture(int width, int height, uint32_t seed) {
  features::RgbImage out{width, height, std::vector<uint8_t>(static_cast<size_t>(width) * height * 3)};
  for (int c = 0; c < 3; ++c) {
    const features::GrayImage channel = Texture(width, height, seed * 3 + c);
    for (size_t i = 0; i < channel.pixels.size(); ++i) out.rgb[i * 3 + c] = channel.pixels[i];
  }
  return out;
}

// A look-alike: `base` with the part right of `from_x` and below `from_y` replaced.
features::RgbImage Variant(const features::RgbImage& base, uint32_t seed, int from_x, int from_y = 0) {
  features::RgbImage out = base;
  const features::RgbImage other = ColourTexture(base.width, base.height, seed);
  for (int y = from_y; y < base.height; ++y) {
    for (int x = from_x; x < base.width; ++x) {
      for (int c = 0; c < 3; ++c) out.rgb[(y * base.width + x) * 3 + c] = other.rgb[(y * base.width + x) * 3 + c];
    }
  }
  return out;
}

FrontReferences References(const std::vector<features::RgbImage>& images, const std::vector<int>& roi_ids) {
  FrontReferences out;
  for (const features::RgbImage& image : images) {
    out.grey.push_back(GreyOf(image));
    out.rgb.push_back(&image);
  }
  out.roi_id = roi_ids;
  return out;
}

struct View {
  Camera camera = Camera::Pinhole(640, 480, 500, 500, 319.5, 239.5);
  Rigid3d world_from_camera;
  features::RgbImage frame_rgb;
  features::GrayImage frame;
};

// A camera 0.8 m in front of the front, 25 deg to its side, looking at its centre; the
// frame shows `reference` on the front's true rectangle.
View ViewOf(const FrontProposal& truth, const features::RgbImage& reference) {
  View v;
  const std::array<Eigen::Vector3d, 4> corners = truth.Corners();
  const Eigen::Vector3d centre = (corners[0] + corners[2]) / 2;
  const Eigen::Vector3d toward_viewer = truth.right_world.cross(truth.up_world);  // the front's normal
  const Eigen::Vector3d eye =
      centre + 0.8 * (Eigen::AngleAxisd(25 * M_PI / 180, truth.up_world) * toward_viewer);
  const Eigen::Vector3d z = (centre - eye).normalized(), x = z.cross(truth.up_world).normalized();
  Eigen::Matrix3d r;
  r.col(0) = x;
  r.col(1) = z.cross(x);
  r.col(2) = z;
  v.world_from_camera = Rigid3d(Eigen::Quaterniond(r), eye);
  const Eigen::Matrix3d h =
      *FrameFromReference(v.camera, v.world_from_camera, corners, reference.width, reference.height);
  cv::Mat frame(480, 640, CV_8UC3, cv::Scalar(90, 90, 90));
  cv::Mat hm(3, 3, CV_64F);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) hm.at<double>(i, j) = h(i, j);
  }
  cv::warpPerspective(cv::Mat(reference.height, reference.width, CV_8UC3, const_cast<uint8_t*>(reference.rgb.data())),
                      frame, hm, frame.size(), cv::INTER_LINEAR, cv::BORDER_TRANSPARENT);
  v.frame_rgb = {640, 480, std::vector<uint8_t>(frame.data, frame.data + frame.total() * 3)};
  v.frame = GreyOf(v.frame_rgb);
  return v;
}

// The front's projected corners (the whole front is in view and unoccluded).
std::vector<Eigen::Vector2d> Outline(const View& v, const FrontProposal& front) {
  std::vector<Eigen::Vector2d> out;
  for (const Eigen::Vector3d& c : front.Corners()) out.push_back(*v.camera.Project(v.world_from_camera.Inverse() * c));
  return out;
}

FrontProposal TrueFront() {
  FrontProposal p;
  p.origin_world = Eigen::Vector3d::Zero();
  p.right_world = Eigen::Vector3d::UnitX();
  p.up_world = Eigen::Vector3d::UnitZ();  // facing -y
  p.left_m = 0.0;
  p.right_m = 0.2;
  p.bottom_m = 0.0;
  p.top_m = 0.3;
  return p;
}

std::vector<FrontView> ViewsOf(const View& v, const FrontProposal& front) {
  return {{&v.frame, &v.frame_rgb, &v.camera, v.world_from_camera, Outline(v, front)}};
}

TEST(MatchFront, AFrontShowsTheReferencePrintedOnItEvenWithItsEdgesACentimetreOff) {
  const std::vector<features::RgbImage> images = {ColourTexture(200, 300, 1), ColourTexture(200, 300, 2),
                                                  ColourTexture(300, 200, 3)};
  const FrontReferences references = References(images, {1, 2, 3});
  const FrontProposal truth = TrueFront();
  FrontProposal proposal = truth;  // the mesh's edges, a voxel off
  proposal.left_m += 0.01;
  proposal.top_m -= 0.01;
  for (size_t shown = 0; shown < images.size(); ++shown) {
    const View v = ViewOf(truth, images[shown]);
    const FrontMatch match = MatchFront(proposal, ViewsOf(v, proposal), references, FrontMatchOptions());
    EXPECT_EQ(match.reference, static_cast<int>(shown));
    EXPECT_GT(match.ncc, 0.9) << shown;
    EXPECT_LT(match.runner_up_ncc, 0.5) << shown;
    EXPECT_NEAR(match.front.left_m, truth.left_m, 0.0051) << shown;
    EXPECT_NEAR(match.front.top_m, truth.top_m, 0.0051) << shown;
    EXPECT_EQ(match.views, 1);

    // The same view as a crop around the outline: the same match.
    std::vector<FrontView> cropped = ViewsOf(v, proposal);
    double min_x = 1e9, min_y = 1e9, max_x = -1e9, max_y = -1e9;
    for (const Eigen::Vector2d& p : cropped[0].outline_px) {
      min_x = std::min(min_x, p.x());
      min_y = std::min(min_y, p.y());
      max_x = std::max(max_x, p.x());
      max_y = std::max(max_y, p.y());
    }
    const cv::Rect box(static_cast<int>(min_x) - 3, static_cast<int>(min_y) - 3, static_cast<int>(max_x - min_x) + 7,
                       static_cast<int>(max_y - min_y) + 7);
    const cv::Mat grey_crop = cv::Mat(480, 640, CV_8UC1, const_cast<uint8_t*>(v.frame.pixels.data()))(box).clone();
    const cv::Mat rgb_crop = cv::Mat(480, 640, CV_8UC3, const_cast<uint8_t*>(v.frame_rgb.rgb.data()))(box).clone();
    const features::GrayImage grey{box.width, box.height, std::vector<uint8_t>(grey_crop.data, grey_crop.data + grey_crop.total())};
    const features::RgbImage rgb{box.width, box.height,
                                 std::vector<uint8_t>(rgb_crop.data, rgb_crop.data + rgb_crop.total() * 3)};
    cropped[0].frame = &grey;
    cropped[0].frame_rgb = &rgb;
    cropped[0].crop_origin_px = Eigen::Vector2d(box.x, box.y);
    for (Eigen::Vector2d& p : cropped[0].outline_px) p -= cropped[0].crop_origin_px;
    const FrontMatch from_crop = MatchFront(proposal, cropped, references, FrontMatchOptions());
    EXPECT_EQ(from_crop.reference, match.reference) << shown;
    EXPECT_NEAR(from_crop.ncc, match.ncc, 1e-9) << shown;
    EXPECT_NEAR(from_crop.front.left_m, match.front.left_m, 1e-9) << shown;
  }
}

TEST(MatchFront, ALookAlikeWhoseDifferenceIsInViewIsToldApartAndAnUnknownFrontMatchesNothing) {
  const features::RgbImage original = ColourTexture(200, 300, 1);
  const std::vector<features::RgbImage> images = {original, Variant(original, 9, original.width / 2)};
  const FrontProposal front = TrueFront();
  const View v = ViewOf(front, images[1]);
  const FrontMatch match = MatchFront(front, ViewsOf(v, front), References(images, {1, 2}), FrontMatchOptions());
  EXPECT_EQ(match.reference, 1);
  EXPECT_GT(match.ncc - match.runner_up_ncc, 0.3);
  // Two parts of one ROI are no rivals: the same look-alike pair as parts of ROI 1.
  EXPECT_EQ(MatchFront(front, ViewsOf(v, front), References(images, {1, 1}), FrontMatchOptions()).reference, 1);

  const features::RgbImage other = ColourTexture(200, 300, 77);
  const View unknown = ViewOf(front, other);
  const FrontMatch none = MatchFront(front, ViewsOf(unknown, front), References(images, {1, 2}), FrontMatchOptions());
  EXPECT_EQ(none.reference, -1);
  EXPECT_LT(none.ncc, 0.4);
}

TEST(MatchFront, LookAlikesThatDifferInACornerAreToldApartByTheirColoursThere) {
  const features::RgbImage original = ColourTexture(200, 300, 1);
  // A variant that differs in the bottom-right sixteenth only: on the whole front the two
  // correlate within the margin of each other.
  const std::vector<features::RgbImage> images = {original, Variant(original, 9, 150, 225)};
  const FrontReferences references = References(images, {1, 2});
  const FrontProposal front = TrueFront();
  const double sigma_fraction = FrontMatchOptions().high_pass_fraction;
  for (int shown = 0; shown < 2; ++shown) {
    const View v = ViewOf(front, images[shown]);
    const std::vector<FrontView> views = ViewsOf(v, front);
    const FrontMatch match = MatchFront(front, views, references, FrontMatchOptions());
    EXPECT_EQ(match.reference, shown);
    EXPECT_EQ(match.runner_up, -1) << "the look-alike lost the contest and is no rival after it";
    // The whole-front correlations, as MatchFront computes them before the contest.
    const std::vector<Eigen::Vector2d>& outline = views[0].outline_px;
    double area = 0;
    for (size_t i = 0; i < outline.size(); ++i) {
      area += outline[i].x() * outline[(i + 1) % 4].y() - outline[i].y() * outline[(i + 1) % 4].x();
    }
    const double sigma = sigma_fraction * std::sqrt(std::abs(area) / 2);
    std::array<double, 2> whole{};
    for (int r = 0; r < 2; ++r) {
      const auto h = FrameFromReference(v.camera, v.world_from_camera, front.Corners(), 200, 300);
      whole[r] = *ReferenceCorrelation(v.frame, references.grey[r], *h, outline, 400, sigma);
    }
    EXPECT_LT(std::abs(whole[0] - whole[1]), FrontMatchOptions().margin) << "shown " << shown;
    // Without colour frames there is no contest: undecided.
    std::vector<FrontView> grey_only = views;
    grey_only[0].frame_rgb = nullptr;
    EXPECT_EQ(MatchFront(front, grey_only, references, FrontMatchOptions()).reference, -1);
  }
}

}  // namespace
}  // namespace a3d::roi
