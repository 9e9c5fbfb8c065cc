// Conversions between Eigen (the project's types) and Bullet's double-precision vectors and
// transforms (through a quaternion), for the gripper, the trial, the oracle and GraspBench. The
// World (world.cpp) keeps its own, which copy the rotation matrix element by element: the
// recorded poses of every scene depend on those bits.
#pragma once

#include <LinearMath/btTransform.h>
#include <Eigen/Geometry>

namespace dbp::sim::internal {

inline btVector3 Bt(const Eigen::Vector3d& v) { return btVector3(v.x(), v.y(), v.z()); }

inline btTransform Bt(const Eigen::Isometry3d& x) {
  const Eigen::Quaterniond q(x.linear());
  return btTransform(btQuaternion(q.x(), q.y(), q.z(), q.w()), Bt(x.translation()));
}

inline Eigen::Vector3d Eig(const btVector3& v) { return Eigen::Vector3d(v.x(), v.y(), v.z()); }

inline Eigen::Isometry3d Eig(const btTransform& t) {
  Eigen::Isometry3d x = Eigen::Isometry3d::Identity();
  const btQuaternion q = t.getRotation();
  x.linear() = Eigen::Quaterniond(q.w(), q.x(), q.y(), q.z()).normalized().toRotationMatrix();
  x.translation() = Eig(t.getOrigin());
  return x;
}

}  // namespace dbp::sim::internal
