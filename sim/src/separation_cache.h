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
