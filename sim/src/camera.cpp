#include "dbp/sim/camera.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <embree3/rtcore.h>
#include <btBulletCollisionCommon.h>
#include <BulletDynamics/Featherstone/btMultiBodyDynamicsWorld.h>

#include "dbp/planner.h"
#include "dbp/sim/world.h"

namespace dbp::sim {
namespace {

std::string Num(double v) {
  std::ostringstream os;
  os.precision(10);
  os << v;
  return os.str();
}

void CheckRange(const std::string& field, double v, double lo, double hi, bool lo_open = false) {
  const bool ok = std::isfinite(v) && (lo_open ? v > lo : v >= lo) && v <= hi;
  if (!ok) {
    throw std::invalid_argument(field + " = " + Num(v) + " is outside " + (lo_open ? "(" : "[") +
                                Num(lo) + ", " + Num(hi) + "]");
  }
}

// Ray direction of pixel (u, v) in the world, scaled so that its z_C component is 1: the ray
// parameter t is then the z-depth.
Eigen::Vector3d PixelRay(const CameraSpec& spec, double u, double v) {
  const Intrinsics& k = spec.intrinsics;
  return spec.X_WC.linear() * Eigen::Vector3d((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0);
}

void ThrowEmbree(RTCDevice device, const char* what) {
  const RTCError e = rtcGetDeviceError(device);
  throw std::runtime_error(std::string("embree: ") + what + " failed (error " +
                           std::to_string(static_cast<int>(e)) + ")");
}

// A committed triangle geometry of `mesh`, with vertices mapped through X.
RTCGeometry MakeTriangles(RTCDevice device, const TriangleMesh& mesh, const Eigen::Isometry3d& X) {
  RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
  if (!g) ThrowEmbree(device, "rtcNewGeometry");
  auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0,
                                                        RTC_FORMAT_FLOAT3, 3 * sizeof(float),
                                                        mesh.vertices_m.size()));
  auto* t = static_cast<unsigned*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0,
                                                           RTC_FORMAT_UINT3, 3 * sizeof(unsigned),
                                                           mesh.triangles.size()));
  if (!v || !t) ThrowEmbree(device, "rtcSetNewGeometryBuffer");
  for (size_t i = 0; i < mesh.vertices_m.size(); ++i) {
    const Eigen::Vector3d p = X * mesh.vertices_m[i];
    v[3 * i] = static_cast<float>(p.x());
    v[3 * i + 1] = static_cast<float>(p.y());
    v[3 * i + 2] = static_cast<float>(p.z());
  }
  for (size_t i = 0; i < mesh.triangles.size(); ++i) {
    for (int k = 0; k < 3; ++k) t[3 * i + k] = static_cast<unsigned>(mesh.triangles[i][k]);
  }
  rtcCommitGeometry(g);
  return g;
}

}  // namespace

Intrinsics D435Intrinsics() {
  Intrinsics k;
  k.fx = 615.0;
  k.fy = 615.0;
  k.cx = 319.5;
  k.cy = 239.5;
  k.width = 640;
  k.height = 480;
  return k;
}

Eigen::Isometry3d LookAt(const Eigen::Vector3d& eye_W, const Eigen::Vector3d& target_W,
                         const Eigen::Vector3d& right_hint_W) {
  if (!eye_W.allFinite() || !target_W.allFinite() || !right_hint_W.allFinite()) {
    throw std::invalid_argument("camera look-at: eye, target and right hint must be finite");
  }
  const Eigen::Vector3d forward = target_W - eye_W;
  if (forward.norm() < 1e-9) {
    throw std::invalid_argument("camera look-at: eye and target coincide");
  }
  const Eigen::Vector3d z = forward.normalized();
  Eigen::Vector3d x = right_hint_W - right_hint_W.dot(z) * z;
  if (x.norm() < 1e-6) {
    throw std::invalid_argument("camera look-at: the right hint is parallel to the view direction");
  }
  x.normalize();
  Eigen::Isometry3d X_WC = Eigen::Isometry3d::Identity();
  X_WC.linear().col(0) = x;
  X_WC.linear().col(1) = z.cross(x);
  X_WC.linear().col(2) = z;
  X_WC.translation() = eye_W;
  return X_WC;
}

Eigen::Isometry3d LookDown(double height_m, double x_m, double y_m, double yaw_rad) {
  if (!std::isfinite(height_m) || !std::isfinite(x_m) || !std::isfinite(y_m) ||
      !std::isfinite(yaw_rad)) {
    throw std::invalid_argument("camera look-down: height, x, y and yaw must be finite");
  }
  const Eigen::Vector3d eye(x_m, y_m, height_m);
  return LookAt(eye, eye - Eigen::Vector3d::UnitZ(),
                Eigen::Vector3d(std::cos(yaw_rad), std::sin(yaw_rad), 0.0));
}

void CameraSpec::Validate() const {
  try {
    intrinsics.Validate();
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("camera.intrinsics: ") + e.what());
  }
  if (intrinsics.width < 1 || intrinsics.width > 8192) {
    throw std::invalid_argument("camera.intrinsics.width = " + std::to_string(intrinsics.width) +
                                " is outside [1, 8192]");
  }
  if (intrinsics.height < 1 || intrinsics.height > 8192) {
    throw std::invalid_argument("camera.intrinsics.height = " +
                                std::to_string(intrinsics.height) + " is outside [1, 8192]");
  }
  if (!X_WC.matrix().allFinite()) throw std::invalid_argument("camera.X_WC is not finite");
  const Eigen::Matrix3d R = X_WC.linear();
  if (!(R.transpose() * R).isApprox(Eigen::Matrix3d::Identity(), 1e-6) || R.determinant() < 0) {
    throw std::invalid_argument("camera.X_WC is not a rigid transform");
  }
  CheckRange("camera.max_range_m", max_range_m, 0.0, 100.0, true);
  CheckRange("camera.mask_shrink_m", mask_shrink_m, 0.0, 0.1);
}

Eigen::Vector3d PixelToWorld(const CameraSpec& spec, double u, double v, double z_m) {
  return spec.X_WC * BackProject(spec.intrinsics, cv::Point2d(u, v), z_m);
}

cv::Mat WorkspaceMask(const CameraSpec& spec, const ContainerSpec& container) {
  spec.Validate();
  container.Validate();
  const Intrinsics& k = spec.intrinsics;
  cv::Mat mask(k.height, k.width, CV_8UC1, cv::Scalar(0));
  const Eigen::Vector3d o = spec.X_WC.translation();
  const double hx = container.inner_size_m.x() / 2 - spec.mask_shrink_m;
  const double hy = container.inner_size_m.y() / 2 - spec.mask_shrink_m;
  const double rim = container.Interior().max().z();
  if (hx <= 0 || hy <= 0) return mask;
  auto inside_at = [&](const Eigen::Vector3d& d, double z, bool* ok) {
    // Where the ray crosses the plane at height z; only forward crossings count.
    const double t = (z - o.z()) / d.z();
    if (!(t > 0)) {
      *ok = false;
      return;
    }
    const Eigen::Vector3d p = o + t * d;
    *ok = std::abs(p.x()) <= hx && std::abs(p.y()) <= hy;
  };
  for (int v = 0; v < k.height; ++v) {
    auto* row = mask.ptr<uint8_t>(v);
    for (int u = 0; u < k.width; ++u) {
      const Eigen::Vector3d d = PixelRay(spec, u, v);
      if (!(d.z() < 0)) continue;  // looking up or sideways: never sees the floor
      bool floor_ok = false, rim_ok = true;
      inside_at(d, 0.0, &floor_ok);
      // A camera below the rim is inside the box: only the floor crossing matters.
      if (o.z() > rim) inside_at(d, rim, &rim_ok);
      if (floor_ok && rim_ok) row[u] = 255;
    }
  }
  return mask;
}

// ---------------------------------------------------------------------------------------------
// The Embree renderer.

struct Camera::Impl {
  CameraSpec spec;
  RTCDevice device = nullptr;
  RTCScene top = nullptr;
  std::vector<RTCScene> prototypes;      // one per object of the world
  std::vector<RTCGeometry> instances;    // attached to `top` with geomID = object id
  std::vector<bool> enabled;
  // The last frame, to trace again only the tiles where something changed: each object's
  // transform as Embree was given it (compared to the bit), its mesh's bounds in its own frame,
  // and the depth and ids traced.
  std::vector<std::array<float, 12>> traced_xfm;
  std::vector<bool> traced_present;
  std::vector<Eigen::AlignedBox3d> local_bounds;
  cv::Mat last_depth, last_ids;
  bool have_frame = false;     // last_depth and last_ids hold the last frame
  std::vector<uint8_t> dirty;  // per 4x4 tile, row-major
  int tiles_x = 0, tiles_y = 0;
  Camera::RenderStats stats;
  uint64_t world_uid = 0;
  uint64_t world_generation = 0;
  cv::Mat mask;
  uint64_t mask_world_uid = 0;
  // Ray directions in the world, laid out as one 16-ray packet per 4x4 tile, row-major tiles.
  struct alignas(64) Packet {
    float dir_x[16], dir_y[16], dir_z[16];
    int valid[16];
  };
  std::vector<Packet> packets;

  ~Impl() {
    Clear();
    if (device) rtcReleaseDevice(device);
  }

  void Clear() {
    for (RTCGeometry g : instances) rtcReleaseGeometry(g);
    instances.clear();
    for (RTCScene s : prototypes) rtcReleaseScene(s);
    prototypes.clear();
    enabled.clear();
    traced_xfm.clear();
    traced_present.clear();
    local_bounds.clear();
    have_frame = false;
    if (top) rtcReleaseScene(top);
    top = nullptr;
    world_uid = 0;
  }

  void BuildScene(const World& world) {
    Clear();
    top = rtcNewScene(device);
    if (!top) ThrowEmbree(device, "rtcNewScene");
    // The top level holds only the container and one instance per object: rebuilt every frame,
    // it costs little at any quality.
    rtcSetSceneBuildQuality(top, RTC_BUILD_QUALITY_MEDIUM);
    TriangleMesh container;
    for (const ShapePart& part : ContainerParts(world.container())) {
      const TriangleMesh m = TriangulatePart(part);
      const int base = static_cast<int>(container.vertices_m.size());
      container.vertices_m.insert(container.vertices_m.end(), m.vertices_m.begin(),
                                  m.vertices_m.end());
      for (const auto& t : m.triangles) {
        container.triangles.emplace_back(t + Eigen::Vector3i::Constant(base));
      }
    }
    RTCGeometry g = MakeTriangles(device, container, Eigen::Isometry3d::Identity());
    rtcAttachGeometryByID(top, g, 0);
    rtcReleaseGeometry(g);
    for (int id = 1; id <= world.object_count(); ++id) {
      RTCScene proto = rtcNewScene(device);
      if (!proto) ThrowEmbree(device, "rtcNewScene");
      // Built once per world and traced every frame: worth the best tree.
      rtcSetSceneBuildQuality(proto, RTC_BUILD_QUALITY_HIGH);
      const TriangleMesh triangles = Triangulate(world.scene().objects[id - 1]);
      Eigen::AlignedBox3d bounds;
      for (const Eigen::Vector3d& v : triangles.vertices_m) bounds.extend(v);
      local_bounds.push_back(bounds);
      RTCGeometry mesh = MakeTriangles(device, triangles, Eigen::Isometry3d::Identity());
      rtcAttachGeometry(proto, mesh);
      rtcReleaseGeometry(mesh);
      rtcCommitScene(proto);
      prototypes.push_back(proto);
      RTCGeometry inst = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_INSTANCE);
      if (!inst) ThrowEmbree(device, "rtcNewGeometry(instance)");
      rtcSetGeometryInstancedScene(inst, proto);
      rtcSetGeometryTimeStepCount(inst, 1);
      const float identity[12] = {1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0};
      rtcSetGeometryTransform(inst, 0, RTC_FORMAT_FLOAT3X4_COLUMN_MAJOR, identity);
      rtcCommitGeometry(inst);
      rtcAttachGeometryByID(top, inst, static_cast<unsigned>(id));
      rtcDisableGeometry(inst);
      instances.push_back(inst);
      enabled.push_back(false);
    }
    traced_xfm.assign(instances.size(), {});
    traced_present.assign(instances.size(), false);
    world_uid = world.uid();
    world_generation = 0;
  }

  // Marks the tiles that may see `bounds` (an object's mesh box in its own frame) placed by the
  // column-major 3x4 transform `xfm`. The box is grown by 1 mm and its image by 2 pixels, far more
  // than the rounding of the single-precision rays and transforms; a box that reaches behind the
  // camera's plane marks every tile.
  void MarkTiles(const std::array<float, 12>& xfm, const Eigen::AlignedBox3d& bounds) {
    if (bounds.isEmpty()) return;
    const Intrinsics& k = spec.intrinsics;
    Eigen::Matrix3d r;
    Eigen::Vector3d t;
    for (int c = 0; c < 3; ++c) {
      for (int i = 0; i < 3; ++i) r(i, c) = xfm[3 * c + i];
    }
    for (int i = 0; i < 3; ++i) t[i] = xfm[9 + i];
    const Eigen::Isometry3d X_CW = spec.X_WC.inverse();
    const Eigen::Vector3d lo = bounds.min().array() - 1e-3, hi = bounds.max().array() + 1e-3;
    double u_lo = 1e300, u_hi = -1e300, v_lo = 1e300, v_hi = -1e300;
    for (int corner = 0; corner < 8; ++corner) {
      const Eigen::Vector3d p_O((corner & 1) ? hi.x() : lo.x(), (corner & 2) ? hi.y() : lo.y(),
                                (corner & 4) ? hi.z() : lo.z());
      const Eigen::Vector3d p_C = X_CW * (r * p_O + t);
      if (!(p_C.z() > 1e-3)) {
        std::fill(dirty.begin(), dirty.end(), 1);
        return;
      }
      const double u = k.fx * p_C.x() / p_C.z() + k.cx, v = k.fy * p_C.y() / p_C.z() + k.cy;
      u_lo = std::min(u_lo, u), u_hi = std::max(u_hi, u);
      v_lo = std::min(v_lo, v), v_hi = std::max(v_hi, v);
    }
    if (!(u_hi >= -2.0 && v_hi >= -2.0 && u_lo <= k.width + 1.0 && v_lo <= k.height + 1.0)) {
      return;  // wholly outside the image
    }
    const auto tile_of = [](double px, int tiles) {
      return std::clamp(static_cast<int>(std::floor(px / 4.0)), 0, tiles - 1);
    };
    const int tx0 = tile_of(u_lo - 2.0, tiles_x), tx1 = tile_of(u_hi + 2.0, tiles_x);
    const int ty0 = tile_of(v_lo - 2.0, tiles_y), ty1 = tile_of(v_hi + 2.0, tiles_y);
    for (int ty = ty0; ty <= ty1; ++ty) {
      std::fill(dirty.begin() + ty * tiles_x + tx0, dirty.begin() + ty * tiles_x + tx1 + 1, 1);
    }
  }

  // Moves the Embree scene to the world as it is now and marks the tiles to trace: all of them
  // without a last frame, else those that may see an object where it was or where it is, for
  // every object that came, went or moved since.
  void Sync(const World& world) {
    if (world_uid != world.uid()) BuildScene(world);
    world_generation = world.generation();
    const Intrinsics& k = spec.intrinsics;
    tiles_x = (k.width + 3) / 4;
    tiles_y = (k.height + 3) / 4;
    const bool have_last = have_frame;
    dirty.assign(static_cast<size_t>(tiles_x) * tiles_y, have_last ? 0 : 1);
    for (int id = 1; id <= world.object_count(); ++id) {
      RTCGeometry inst = instances[id - 1];
      const bool present = world.IsPresent(id);
      std::array<float, 12> xfm{};
      if (present) {
        const Eigen::Isometry3d X = world.ObjectPose(id);
        for (int c = 0; c < 3; ++c) {
          for (int r = 0; r < 3; ++r) xfm[3 * c + r] = static_cast<float>(X.linear()(r, c));
        }
        for (int r = 0; r < 3; ++r) xfm[9 + r] = static_cast<float>(X.translation()[r]);
      }
      const bool was = traced_present[id - 1];
      const bool moved =
          present && was && std::memcmp(xfm.data(), traced_xfm[id - 1].data(), sizeof(xfm)) != 0;
      if (have_last && (present != was || moved)) {
        if (was) MarkTiles(traced_xfm[id - 1], local_bounds[id - 1]);
        if (present) MarkTiles(xfm, local_bounds[id - 1]);
      }
      traced_present[id - 1] = present;
      if (present) traced_xfm[id - 1] = xfm;
      if (present != enabled[id - 1]) {
        if (present) {
          rtcEnableGeometry(inst);
        } else {
          rtcDisableGeometry(inst);
        }
        enabled[id - 1] = present;
      }
      if (!present || (was && !moved)) continue;  // unchanged since the last frame
      rtcSetGeometryTransform(inst, 0, RTC_FORMAT_FLOAT3X4_COLUMN_MAJOR, xfm.data());
      rtcCommitGeometry(inst);
    }
    rtcCommitScene(top);
  }
};

Camera::Camera(const CameraSpec& spec) : impl_(std::make_unique<Impl>()) {
  spec.Validate();
  impl_->spec = spec;
  // One thread: the renderer runs beside the physics on the same core.
  impl_->device = rtcNewDevice("threads=1");
  if (!impl_->device) throw std::runtime_error("embree: rtcNewDevice failed");
  const Intrinsics& k = spec.intrinsics;
  for (int v0 = 0; v0 < k.height; v0 += 4) {
    for (int u0 = 0; u0 < k.width; u0 += 4) {
      Impl::Packet p;
      for (int j = 0; j < 16; ++j) {
        const int u = u0 + (j & 3), v = v0 + (j >> 2);
        const bool in = u < k.width && v < k.height;
        const Eigen::Vector3d d = PixelRay(spec, in ? u : u0, in ? v : v0);
        p.dir_x[j] = static_cast<float>(d.x());
        p.dir_y[j] = static_cast<float>(d.y());
        p.dir_z[j] = static_cast<float>(d.z());
        p.valid[j] = in ? -1 : 0;
      }
      impl_->packets.push_back(p);
    }
  }
}

Camera::~Camera() = default;

const CameraSpec& Camera::spec() const { return impl_->spec; }

Frame Camera::Render(const World& world) {
  Frame f;
  RenderInto(world, &f);
  return f;
}

void Camera::RenderInto(const World& world, Frame* frame) {
  if (frame == nullptr) throw std::invalid_argument("RenderInto: frame is null");
  Impl& m = *impl_;
  m.Sync(world);
  const Intrinsics& k = m.spec.intrinsics;
  Frame& f = *frame;
  f.intrinsics = k;
  f.X_WC = m.spec.X_WC;
  m.last_depth.create(k.height, k.width, CV_32FC1);  // allocates only the first time
  m.last_ids.create(k.height, k.width, CV_16UC1);
  if (m.mask_world_uid != world.uid()) {
    m.mask = WorkspaceMask(m.spec, world.container());
    m.mask_world_uid = world.uid();
  }
  m.mask.copyTo(f.mask);

  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  alignas(64) RTCRayHit16 rh;
  const Eigen::Vector3d o = m.spec.X_WC.translation();
  for (int j = 0; j < 16; ++j) {
    rh.ray.org_x[j] = static_cast<float>(o.x());
    rh.ray.org_y[j] = static_cast<float>(o.y());
    rh.ray.org_z[j] = static_cast<float>(o.z());
    rh.ray.tnear[j] = 0.0f;
    rh.ray.time[j] = 0.0f;
    rh.ray.mask[j] = 0xFFFFFFFFu;
    rh.ray.id[j] = static_cast<unsigned>(j);
    rh.ray.flags[j] = 0;
  }
  const float far = static_cast<float>(m.spec.max_range_m);
  // 4x4 pixel tiles, one 16-ray packet each, in the order the packets were laid out; only the
  // tiles Sync marked are traced, the others keep what the last frame traced.
  size_t tile = 0;
  m.stats = {static_cast<int>(m.dirty.size()), 0};
  for (int v0 = 0; v0 < k.height; v0 += 4) {
    for (int u0 = 0; u0 < k.width; u0 += 4, ++tile) {
      if (!m.dirty[tile]) continue;
      ++m.stats.traced_tiles;
      const Impl::Packet& p = m.packets[tile];
      std::memcpy(rh.ray.dir_x, p.dir_x, sizeof(p.dir_x));
      std::memcpy(rh.ray.dir_y, p.dir_y, sizeof(p.dir_y));
      std::memcpy(rh.ray.dir_z, p.dir_z, sizeof(p.dir_z));
      for (int j = 0; j < 16; ++j) {
        rh.ray.tfar[j] = far;
        rh.hit.geomID[j] = RTC_INVALID_GEOMETRY_ID;
        rh.hit.instID[0][j] = RTC_INVALID_GEOMETRY_ID;
      }
      rtcIntersect16(p.valid, m.top, &context, &rh);
      const int rows = std::min(4, k.height - v0), cols = std::min(4, k.width - u0);
      for (int r = 0; r < rows; ++r) {
        float* depth = m.last_depth.ptr<float>(v0 + r) + u0;
        uint16_t* ids = m.last_ids.ptr<uint16_t>(v0 + r) + u0;
        for (int c = 0; c < cols; ++c) {
          const int j = 4 * r + c;
          const bool hit = rh.hit.geomID[j] != RTC_INVALID_GEOMETRY_ID;
          const unsigned inst = rh.hit.instID[0][j];
          depth[c] = hit ? rh.ray.tfar[j] : 0.0f;
          ids[c] = hit && inst != RTC_INVALID_GEOMETRY_ID ? static_cast<uint16_t>(inst) : 0;
        }
      }
    }
  }
  m.have_frame = true;
  // Reuses the frame's buffers when they have the right size and type.
  m.last_depth.copyTo(f.depth_m);
  m.last_ids.copyTo(f.ids);
}

Camera::RenderStats Camera::last_render() const { return impl_->stats; }

void Camera::Invalidate() { impl_->have_frame = false; }

// ---------------------------------------------------------------------------------------------
// The reference path.

namespace {
struct SceneRayCallback : btCollisionWorld::ClosestRayResultCallback {
  using ClosestRayResultCallback::ClosestRayResultCallback;
  bool needsCollision(btBroadphaseProxy* proxy) const override {
    if (!ClosestRayResultCallback::needsCollision(proxy)) return false;
    const auto* object = static_cast<const btCollisionObject*>(proxy->m_clientObject);
    return object->getUserIndex() >= 0;  // never the gripper
  }
};
}  // namespace

Frame RenderWithBullet(const World& world, const CameraSpec& spec) {
  spec.Validate();
  const Intrinsics& k = spec.intrinsics;
  Frame f;
  f.intrinsics = k;
  f.X_WC = spec.X_WC;
  f.depth_m = cv::Mat(k.height, k.width, CV_32FC1, cv::Scalar(0));
  f.ids = cv::Mat(k.height, k.width, CV_16UC1, cv::Scalar(0));
  f.mask = WorkspaceMask(spec, world.container());
  const Eigen::Vector3d o = spec.X_WC.translation();
  const btVector3 from(o.x(), o.y(), o.z());
  const btCollisionWorld& cw = world.dynamics_world();
  for (int v = 0; v < k.height; ++v) {
    for (int u = 0; u < k.width; ++u) {
      const Eigen::Vector3d end = o + spec.max_range_m * PixelRay(spec, u, v);
      const btVector3 to(end.x(), end.y(), end.z());
      SceneRayCallback cb(from, to);
      cw.rayTest(from, to, cb);
      if (!cb.hasHit()) continue;
      f.depth_m.at<float>(v, u) = static_cast<float>(cb.m_closestHitFraction * spec.max_range_m);
      f.ids.at<uint16_t>(v, u) = static_cast<uint16_t>(cb.m_collisionObject->getUserIndex());
    }
  }
  return f;
}

}  // namespace dbp::sim
