// The simulated depth camera: a pinhole camera that ray-casts the world.
//
// Frames: the camera frame C is OpenCV's (x right, y down, z forward); X_WC is its pose in the world
// W (z up, container floor at z = 0). Pixel (u, v) has its ray through ((u - cx)/fx, (v - cy)/fy, 1)
// in C. Outputs:
//   depth  CV_32FC1, the z-depth along z_C [m] of the first surface hit (container, table, ground or
//          object; never the gripper); 0 where nothing is hit within max_range_m.
//   ids    CV_16UC1, 0 = container, table, ground or nothing; 1 + i = object i of the scene.
//   mask   CV_8UC1 0/255, the workspace: pixels whose ray enters the container's interior through
//          its top opening and reaches its floor without touching a wall (the interior projected
//          into the image), shrunk by mask_shrink_m. The planner never plans outside it.
// Two ray paths exist: the fast one (Embree, 16-ray packets over 4x4 tiles, one thread) used by
// Camera::Render, and Bullet's own btCollisionWorld::rayTest per pixel (RenderWithBullet, about 2 s
// a 640x480 frame), kept as the reference the fast path is tested against.
#pragma once

#include <cstdint>
#include <memory>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "dbp/types.h"

namespace dbp::sim {

class World;
struct ContainerSpec;

/// RealSense-D435-like depth intrinsics: 640x480, fx = fy = 615 px, principal point at the image
/// centre (319.5, 239.5): about 55 x 43 deg field of view, the focal length a D435 reports for its
/// 640x480 colour-aligned depth stream.
Intrinsics D435Intrinsics();

/// Camera pose looking from `eye_W` at `target_W` [m], with image right (x_C) as close as possible
/// to `right_hint_W`. Throws std::invalid_argument if eye == target or the hint is parallel to the
/// viewing direction.
Eigen::Isometry3d LookAt(const Eigen::Vector3d& eye_W, const Eigen::Vector3d& target_W,
                         const Eigen::Vector3d& right_hint_W = Eigen::Vector3d::UnitX());

/// Camera `height_m` above the point (x_m, y_m, 0), looking straight down (z_C = -z_W), image
/// right along world +x rotated by yaw_rad about z_W.
Eigen::Isometry3d LookDown(double height_m, double x_m = 0.0, double y_m = 0.0,
                           double yaw_rad = 0.0);

/// The camera of a scene.
struct CameraSpec {
  /// Pinhole intrinsics; width and height must be given (> 0, at most 8192). Default D435-like.
  Intrinsics intrinsics = D435Intrinsics();
  /// Camera pose in the world. Default 0.85 m above the container floor's centre, looking down:
  /// the whole interior of a 390 x 480 x 250 mm bin, rim included, is then in view.
  Eigen::Isometry3d X_WC = LookDown(0.85);
  /// Rays that hit nothing closer than this along z_C read 0 [m], in (0, 100]. Default 10 m.
  double max_range_m = 10.0;
  /// The workspace mask is the interior shrunk by this on every side [m], in [0, 0.1].
  /// Default 0.005: the planner keeps clear of the last pixels beside the wall.
  double mask_shrink_m = 0.005;

  /// Throws std::invalid_argument naming the field ("camera.<field>") and the bad value.
  void Validate() const;
};

/// One rendered frame.
struct Frame {
  cv::Mat depth_m;        ///< CV_32FC1 z-depth [m], 0 = nothing hit
  cv::Mat ids;            ///< CV_16UC1 object ids (0 = container/table/ground/nothing)
  cv::Mat mask;           ///< CV_8UC1 0/255 workspace mask
  Intrinsics intrinsics;  ///< the camera's intrinsics
  Eigen::Isometry3d X_WC = Eigen::Isometry3d::Identity();  ///< the camera's pose
};

/// The workspace mask of `container` seen by `camera` (see the file comment). CV_8UC1 0/255.
cv::Mat WorkspaceMask(const CameraSpec& camera, const ContainerSpec& container);

/// The fast renderer. It mirrors the world's container and present objects in an Embree scene
/// (one instance per object, moved to the object's pose on every Render) and traces one ray per
/// pixel where anything changed since its last frame (RenderStats). Not thread-safe; one Camera per
/// thread. A Camera may render several Worlds, one after the other (it rebuilds its scene when the
/// world changes).
class Camera {
 public:
  /// Throws std::invalid_argument if the spec is invalid, std::runtime_error if Embree fails.
  explicit Camera(const CameraSpec& spec);
  ~Camera();
  Camera(const Camera&) = delete;
  Camera& operator=(const Camera&) = delete;

  const CameraSpec& spec() const;

  /// Renders depth, ids and workspace mask of `world` as it is now (removed objects are not seen).
  Frame Render(const World& world);
  /// The same into `frame`, reusing its images' memory when they already have the right size and
  /// type (a render loop then allocates nothing). Throws std::invalid_argument if frame is null.
  void RenderInto(const World& world, Frame* frame);

  /// How much of the image the last render traced. A render traces again only the 4 x 4 pixel
  /// tiles that may see an object that came, went or moved (its transform changed in any bit)
  /// since the Camera's last frame, and copies the others from that frame: what it returns is
  /// the same, to the bit, as a full trace (tests/sim/camera_test.cpp).
  struct RenderStats {
    int tiles = 0;         ///< 4 x 4 pixel tiles in the image
    int traced_tiles = 0;  ///< of them traced by the last render
  };
  RenderStats last_render() const;
  /// Forgets the last frame: the next render traces every tile.
  void Invalidate();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// The reference path: depth and ids by Bullet's btCollisionWorld::rayTest, one ray per pixel,
/// through `world`'s collision world, ignoring gripper parts (user index < 0). Slow (about 6 us a
/// ray): use small images in tests. The mask is computed as in Camera::Render.
Frame RenderWithBullet(const World& world, const CameraSpec& spec);

/// Camera-frame point (u, v, z) back-projected and moved to the world: X_WC * BackProject(...).
Eigen::Vector3d PixelToWorld(const CameraSpec& spec, double u, double v, double z_m);

}  // namespace dbp::sim
