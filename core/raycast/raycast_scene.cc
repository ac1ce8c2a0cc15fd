#include "core/raycast/raycast_scene.h"

#include <embree3/rtcore.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "absl/strings/str_cat.h"
#include "core/util/status.h"

namespace a3d {
namespace {

constexpr int kPacketSize = 16;

const char* EmbreeErrorName(RTCError error) {
  switch (error) {
    case RTC_ERROR_NONE: return "none";
    case RTC_ERROR_UNKNOWN: return "unknown error";
    case RTC_ERROR_INVALID_ARGUMENT: return "invalid argument";
    case RTC_ERROR_INVALID_OPERATION: return "invalid operation";
    case RTC_ERROR_OUT_OF_MEMORY: return "out of memory";
    case RTC_ERROR_UNSUPPORTED_CPU: return "unsupported CPU";
    case RTC_ERROR_CANCELLED: return "cancelled";
  }
  return "unrecognised error";
}

// The unit direction and true, or false for a zero or non-finite direction.
bool Normalize(const Eigen::Vector3f& direction, Eigen::Vector3f* unit) {
  const float norm = direction.norm();
  if (!(norm > 0) || !std::isfinite(norm)) return false;
  *unit = direction / norm;
  return true;
}

RTCRayHit MakeRayHit(const Eigen::Vector3f& origin, const Eigen::Vector3f& unit_direction,
                     float t_min, float t_max) {
  RTCRayHit ray_hit;
  RTCRay& ray = ray_hit.ray;
  ray.org_x = origin.x();
  ray.org_y = origin.y();
  ray.org_z = origin.z();
  ray.dir_x = unit_direction.x();
  ray.dir_y = unit_direction.y();
  ray.dir_z = unit_direction.z();
  ray.tnear = t_min;
  ray.tfar = t_max;
  ray.time = 0;
  ray.mask = 0xFFFFFFFFu;
  ray.id = 0;
  ray.flags = 0;
  ray_hit.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  ray_hit.hit.primID = RTC_INVALID_GEOMETRY_ID;
  ray_hit.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  return ray_hit;
}

void SetPacketLane(const Eigen::Vector3f& origin, const Eigen::Vector3f& unit_direction,
                   int lane, RTCRayHit16* packet) {
  RTCRay16& ray = packet->ray;
  ray.org_x[lane] = origin.x();
  ray.org_y[lane] = origin.y();
  ray.org_z[lane] = origin.z();
  ray.dir_x[lane] = unit_direction.x();
  ray.dir_y[lane] = unit_direction.y();
  ray.dir_z[lane] = unit_direction.z();
  ray.tnear[lane] = 0;
  ray.tfar[lane] = std::numeric_limits<float>::infinity();
  ray.time[lane] = 0;
  ray.mask[lane] = 0xFFFFFFFFu;
  ray.id[lane] = lane;
  ray.flags[lane] = 0;
  packet->hit.geomID[lane] = RTC_INVALID_GEOMETRY_ID;
  packet->hit.instID[0][lane] = RTC_INVALID_GEOMETRY_ID;
}

RayHit PacketLaneHit(const RTCRayHit16& packet, int lane) {
  RayHit hit;
  if (packet.hit.geomID[lane] == RTC_INVALID_GEOMETRY_ID) return hit;
  hit.distance_m = packet.ray.tfar[lane];
  hit.face_id = static_cast<int>(packet.hit.primID[lane]);
  hit.barycentric_uv = {packet.hit.u[lane], packet.hit.v[lane]};
  hit.normal_world = {packet.hit.Ng_x[lane], packet.hit.Ng_y[lane], packet.hit.Ng_z[lane]};
  return hit;
}

}  // namespace

struct RaycastScene::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  std::vector<Eigen::Vector3f> vertices;
  std::vector<Eigen::Vector3i> faces;
  std::string last_error;  // written by Embree's error callback during Create only

  ~Impl() {
    if (scene != nullptr) rtcReleaseScene(scene);
    if (device != nullptr) rtcReleaseDevice(device);
  }

  absl::Status CheckDevice(std::string_view step) const;
  absl::Status Build();
};

absl::Status RaycastScene::Impl::CheckDevice(std::string_view step) const {
  const RTCError error = rtcGetDeviceError(device);
  if (error == RTC_ERROR_NONE) return absl::OkStatus();
  const std::string message = absl::StrCat("Embree failed to ", ToAbsl(step), ": ",
                                           EmbreeErrorName(error), " (", last_error, ")");
  if (error == RTC_ERROR_OUT_OF_MEMORY) return absl::ResourceExhaustedError(message);
  return absl::InternalError(message);
}

absl::Status RaycastScene::Impl::Build() {
  device = rtcNewDevice(nullptr);
  if (device == nullptr) {
    return absl::InternalError(absl::StrCat("Embree failed to create a device: ",
                                            EmbreeErrorName(rtcGetDeviceError(nullptr))));
  }
  rtcSetDeviceErrorFunction(
      device,
      [](void* user, RTCError, const char* text) {
        static_cast<std::string*>(user)->assign(text != nullptr ? text : "");
      },
      &last_error);
  scene = rtcNewScene(device);
  A3D_RETURN_IF_ERROR(CheckDevice("create a scene"));
  if (!faces.empty()) {
    RTCGeometry geometry = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
    auto* vertex_buffer = static_cast<float*>(rtcSetNewGeometryBuffer(
        geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), vertices.size()));
    auto* index_buffer = static_cast<uint32_t*>(rtcSetNewGeometryBuffer(
        geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(uint32_t), faces.size()));
    if (vertex_buffer == nullptr || index_buffer == nullptr) {
      rtcReleaseGeometry(geometry);
      return CheckDevice("allocate mesh buffers");
    }
    for (size_t v = 0; v < vertices.size(); ++v) {
      for (int axis = 0; axis < 3; ++axis) vertex_buffer[3 * v + axis] = vertices[v][axis];
    }
    for (size_t f = 0; f < faces.size(); ++f) {
      for (int corner = 0; corner < 3; ++corner) index_buffer[3 * f + corner] = faces[f][corner];
    }
    rtcCommitGeometry(geometry);
    rtcAttachGeometry(scene, geometry);
    rtcReleaseGeometry(geometry);
  }
  rtcSetSceneBuildQuality(scene, RTC_BUILD_QUALITY_HIGH);
  rtcCommitScene(scene);
  return CheckDevice("build the scene");
}

RaycastScene::RaycastScene(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
RaycastScene::~RaycastScene() = default;

absl::StatusOr<std::unique_ptr<RaycastScene>> RaycastScene::Create(
    const std::vector<Eigen::Vector3f>& vertices, const std::vector<Eigen::Vector3i>& faces) {
  A3D_RETURN_IF_ERROR(
      Annotate(ValidateFaceIndices(faces, vertices.size()), "building a raycast scene"));
  auto impl = std::make_unique<Impl>();
  impl->vertices = vertices;
  impl->faces = faces;
  A3D_RETURN_IF_ERROR(impl->Build());
  return std::unique_ptr<RaycastScene>(new RaycastScene(std::move(impl)));
}

absl::StatusOr<std::unique_ptr<RaycastScene>> RaycastScene::Create(const TriangleMesh& mesh) {
  return Create(mesh.vertices, mesh.faces);
}

RayHit RaycastScene::Cast(const Eigen::Vector3f& origin_world,
                          const Eigen::Vector3f& direction_world, float t_min,
                          float t_max) const {
  Eigen::Vector3f direction;
  if (!Normalize(direction_world, &direction) || !(t_min <= t_max)) return RayHit();
  RTCRayHit ray_hit = MakeRayHit(origin_world, direction, t_min, t_max);
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  rtcIntersect1(impl_->scene, &context, &ray_hit);
  RayHit hit;
  if (ray_hit.hit.geomID == RTC_INVALID_GEOMETRY_ID) return hit;
  hit.distance_m = ray_hit.ray.tfar;
  hit.face_id = static_cast<int>(ray_hit.hit.primID);
  hit.barycentric_uv = {ray_hit.hit.u, ray_hit.hit.v};
  hit.normal_world = {ray_hit.hit.Ng_x, ray_hit.hit.Ng_y, ray_hit.hit.Ng_z};
  return hit;
}

void RaycastScene::CastBatch(const std::vector<Eigen::Vector3f>& origins,
                             const std::vector<Eigen::Vector3f>& directions,
                             std::vector<RayHit>* hits) const {
  const size_t count = std::min(origins.size(), directions.size());
  hits->assign(count, RayHit());
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  for (size_t start = 0; start < count; start += kPacketSize) {
    alignas(64) RTCRayHit16 packet;
    alignas(64) int valid[kPacketSize];
    for (int lane = 0; lane < kPacketSize; ++lane) {
      Eigen::Vector3f direction;
      const size_t i = start + lane;
      valid[lane] = i < count && Normalize(directions[i], &direction) ? -1 : 0;
      if (valid[lane] != 0) SetPacketLane(origins[i], direction, lane, &packet);
    }
    rtcIntersect16(valid, impl_->scene, &context, &packet);
    for (int lane = 0; lane < kPacketSize; ++lane) {
      if (valid[lane] != 0) (*hits)[start + lane] = PacketLaneHit(packet, lane);
    }
  }
}

bool RaycastScene::Occluded(const Eigen::Vector3f& origin_world,
                            const Eigen::Vector3f& direction_world, float t_max) const {
  Eigen::Vector3f direction;
  if (!Normalize(direction_world, &direction) || !(t_max > 0)) return false;
  RTCRayHit ray_hit = MakeRayHit(origin_world, direction, 0, t_max);
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  rtcOccluded1(impl_->scene, &context, &ray_hit.ray);
  return ray_hit.ray.tfar < 0;  // Embree sets tfar to -inf on a hit
}

namespace {

struct ClosestQuery {
  const std::vector<Eigen::Vector3f>* vertices;
  const std::vector<Eigen::Vector3i>* faces;
  ClosestPoint best;
};

// Embree calls this for every face whose bounds reach the query sphere; shrinking the
// radius to the best distance so far prunes the rest of the traversal.
bool ClosestPointCallback(RTCPointQueryFunctionArguments* args) {
  auto* query = static_cast<ClosestQuery*>(args->userPtr);
  const Eigen::Vector3f p(args->query->x, args->query->y, args->query->z);
  const Eigen::Vector3i& face = (*query->faces)[args->primID];
  const std::vector<Eigen::Vector3f>& v = *query->vertices;
  const Eigen::Vector3f q = ClosestPointOnTriangle(p, v[face[0]], v[face[1]], v[face[2]]);
  const float distance = (q - p).norm();
  if (!(distance <= args->query->radius) || !(distance < query->best.distance_m)) return false;
  query->best = {q, static_cast<int>(args->primID), distance};
  args->query->radius = distance;
  return true;
}

}  // namespace

ClosestPoint RaycastScene::Closest(const Eigen::Vector3f& p_world, float max_distance_m) const {
  ClosestQuery query{&impl_->vertices, &impl_->faces, ClosestPoint()};
  if (!(max_distance_m >= 0) || !p_world.allFinite()) return query.best;
  alignas(16) RTCPointQuery point_query;
  point_query.x = p_world.x();
  point_query.y = p_world.y();
  point_query.z = p_world.z();
  point_query.time = 0;
  point_query.radius = max_distance_m;
  alignas(16) RTCPointQueryContext context;
  rtcInitPointQueryContext(&context);
  rtcPointQuery(impl_->scene, &point_query, &context, ClosestPointCallback, &query);
  return query.best;
}

int RaycastScene::num_faces() const { return static_cast<int>(impl_->faces.size()); }
const std::vector<Eigen::Vector3f>& RaycastScene::vertices() const { return impl_->vertices; }
const std::vector<Eigen::Vector3i>& RaycastScene::faces() const { return impl_->faces; }

}  // namespace a3d
