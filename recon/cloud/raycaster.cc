#include "recon/cloud/raycaster.h"

#include <limits>
#include <string>

#include <embree3/rtcore.h>

namespace viewsphere {

struct MeshRaycaster::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  ~Impl() {
    if (scene) rtcReleaseScene(scene);
    if (device) rtcReleaseDevice(device);
  }
};

MeshRaycaster::MeshRaycaster(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
MeshRaycaster::~MeshRaycaster() = default;

StatusOr<std::unique_ptr<MeshRaycaster>> MeshRaycaster::Create(const std::vector<Eigen::Vector3d>& vertices,
                                                              const std::vector<Eigen::Vector3i>& triangles) {
  for (size_t t = 0; t < triangles.size(); ++t)
    for (int k = 0; k < 3; ++k)
      if (triangles[t][k] < 0 || static_cast<size_t>(triangles[t][k]) >= vertices.size())
        return Status(StatusCode::kInvalidArgument, "ray casting: triangle " + std::to_string(t) + " names vertex " +
                                                        std::to_string(triangles[t][k]) + " of " +
                                                        std::to_string(vertices.size()));
  auto impl = std::make_unique<Impl>();
  impl->device = rtcNewDevice(nullptr);
  if (!impl->device)
    return Status(StatusCode::kInternal, "ray casting: Embree could not make a device (error " +
                                             std::to_string(static_cast<int>(rtcGetDeviceError(nullptr))) + ")");
  impl->scene = rtcNewScene(impl->device);
  if (!triangles.empty()) {
    RTCGeometry geometry = rtcNewGeometry(impl->device, RTC_GEOMETRY_TYPE_TRIANGLE);
    float* v = static_cast<float*>(rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                           3 * sizeof(float), vertices.size()));
    unsigned* index = static_cast<unsigned*>(rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_INDEX, 0,
                                                                     RTC_FORMAT_UINT3, 3 * sizeof(unsigned),
                                                                     triangles.size()));
    if (!v || !index) {
      rtcReleaseGeometry(geometry);
      return Status(StatusCode::kInternal, "ray casting: Embree could not allocate the mesh's buffers");
    }
    for (size_t i = 0; i < vertices.size(); ++i)
      for (int k = 0; k < 3; ++k) v[3 * i + k] = static_cast<float>(vertices[i][k]);
    for (size_t t = 0; t < triangles.size(); ++t)
      for (int k = 0; k < 3; ++k) index[3 * t + k] = static_cast<unsigned>(triangles[t][k]);
    rtcCommitGeometry(geometry);
    rtcAttachGeometry(impl->scene, geometry);
    rtcReleaseGeometry(geometry);
  }
  rtcCommitScene(impl->scene);
  return std::unique_ptr<MeshRaycaster>(new MeshRaycaster(std::move(impl)));
}

namespace {

void SetRay(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction, double max_t, RTCRay* ray) {
  ray->org_x = static_cast<float>(origin.x());
  ray->org_y = static_cast<float>(origin.y());
  ray->org_z = static_cast<float>(origin.z());
  ray->dir_x = static_cast<float>(direction.x());
  ray->dir_y = static_cast<float>(direction.y());
  ray->dir_z = static_cast<float>(direction.z());
  ray->tnear = 0.0f;
  ray->tfar = static_cast<float>(max_t);
  ray->time = 0.0f;
  ray->mask = 0xFFFFFFFFu;  // every geometry: Debian's Embree tests ray masks
  ray->id = 0;
  ray->flags = 0;
}

}  // namespace

bool MeshRaycaster::Occluded(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction) const {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRay ray;
  SetRay(origin, direction, 1.0, &ray);
  rtcOccluded1(impl_->scene, &context, &ray);
  return ray.tfar < 0.0f;  // Embree sets tfar to -inf on a hit
}

double MeshRaycaster::FirstHit(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction, double max_t) const {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRayHit hit;
  SetRay(origin, direction, max_t, &hit.ray);
  hit.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  hit.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(impl_->scene, &context, &hit);
  return hit.hit.geomID == RTC_INVALID_GEOMETRY_ID ? -1.0 : static_cast<double>(hit.ray.tfar);
}

}  // namespace viewsphere
