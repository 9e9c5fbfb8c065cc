// Every object's pose of a world, and whether two such lists are the same to the bit.
#pragma once

#include <cstring>
#include <vector>

#include <Eigen/Geometry>

#include "dbp/sim/world.h"

namespace dbp::test {

// Every object's pose (the last seen for an absent one), by id.
inline std::vector<Eigen::Isometry3d> Poses(const sim::World& world) {
  std::vector<Eigen::Isometry3d> out;
  for (int id = 1; id <= world.object_count(); ++id) out.push_back(world.ObjectPose(id));
  return out;
}

inline bool SameBits(const std::vector<Eigen::Isometry3d>& a,
                     const std::vector<Eigen::Isometry3d>& b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i) {
    if (std::memcmp(a[i].data(), b[i].data(), sizeof(double) * 16) != 0) return false;
  }
  return true;
}

}  // namespace dbp::test
