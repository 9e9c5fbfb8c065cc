// A convex-convex collision algorithm that remembers, for each pair of convex parts, an axis along
// which they were last seen apart, and skips the pair's GJK while that axis still proves them too
// far apart for a contact. The contacts are Bullet's own: a pair the axis cannot rule out goes
// through Bullet's btConvexConvexAlgorithm, unchanged.
//
// Why it is exact: Bullet keeps a point only if its distance is at most the manifold's
// contact-breaking threshold (btManifoldResult::addContactPoint), and GJK's distance is never
// below the true distance of the two shapes' cores less their margins. Along any unit axis n, the
// gap between A's lowest and B's highest support point is at most that true distance. So when
// the gap less both margins exceeds the threshold, Bullet's GJK adds no point, and what is left of
// its step (the manifold's refresh) is done here the same way.
//
// Most pairs of a settled pile are still ruled out step after step by the same axis, and the two
// support points cost a search of each hull's vertices. So the gap last found along the axis is
// kept with the two poses it was found at: since then no point of A's core has moved along the
// axis by more than |n . dt_A| + |(R_A - R_A0)^T n| r_A (r_A bounding the core's distance from
// A's origin), and the same for B. While the kept gap less both moves still exceeds the limit by a
// margin (1e-9 m) far above the rounding of either, the support points would rule the pair out
// too; only when it does not are they searched. The decisions, and so the contacts, are the same.
#pragma once

#include <cstdint>
#include <memory>

class btCollisionConfiguration;
class btCollisionDispatcher;

namespace dbp::sim::internal {

// What the algorithms of one dispatcher did, summed since it was registered.
struct SeparationCounts {
  int64_t calls = 0;         // convex pairs processed
  int64_t cached_apart = 0;  // ruled out by the remembered axis (no GJK at all)
  int64_t moved_little = 0;  // of them, without a support point: see Algorithm::processCollision
  int64_t found_apart = 0;   // ruled out by a new axis (one GJK, no contact generation)
  int64_t bullet = 0;        // handed to Bullet's algorithm
};

// Owns the create functions; must outlive the dispatcher it was registered on.
class SeparationCache {
 public:
  SeparationCache();
  ~SeparationCache();
  SeparationCache(const SeparationCache&) = delete;
  SeparationCache& operator=(const SeparationCache&) = delete;

  // Registers the algorithm on the dispatcher for every pair of the convex shape types the world
  // uses (boxes, cylinders, spheres, convex hulls) that the configuration hands to
  // btConvexConvexAlgorithm, i.e. to the same create function as a pair of hulls (so not
  // box-box or sphere-sphere, which have their own).
  void Register(btCollisionConfiguration& config, btCollisionDispatcher& dispatcher);

  const SeparationCounts& counts() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace dbp::sim::internal
