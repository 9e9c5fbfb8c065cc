#include "separation_cache.h"

#include <new>
#include <stdexcept>
#include <string>

#include <BulletCollision/BroadphaseCollision/btBroadphaseProxy.h>
#include <BulletCollision/CollisionDispatch/btActivatingCollisionAlgorithm.h>
#include <BulletCollision/CollisionDispatch/btCollisionConfiguration.h>
#include <BulletCollision/CollisionDispatch/btCollisionDispatcher.h>
#include <BulletCollision/CollisionDispatch/btCollisionObjectWrapper.h>
#include <BulletCollision/CollisionDispatch/btConvexConvexAlgorithm.h>
#include <BulletCollision/CollisionDispatch/btManifoldResult.h>
#include <BulletCollision/CollisionShapes/btConvexShape.h>
#include <BulletCollision/NarrowPhaseCollision/btGjkEpaPenetrationDepthSolver.h>
#include <BulletCollision/NarrowPhaseCollision/btGjkPairDetector.h>
#include <BulletCollision/NarrowPhaseCollision/btPersistentManifold.h>
#include <BulletCollision/NarrowPhaseCollision/btVoronoiSimplexSolver.h>
#include <LinearMath/btPoolAllocator.h>

namespace dbp::sim::internal {
namespace {

// Bullet's own defaults for btConvexConvexAlgorithm in btDefaultCollisionConfiguration.
constexpr int kPerturbationIterations = 0;
constexpr int kPerturbationThreshold = 3;
// Below Bullet's rounding of a distance of a few centimetres by many orders, above ours.
constexpr btScalar kSafety = 1e-9;
// What the bound on a pair's gap must exceed the limit by before it rules the pair out without its
// support points: many orders above the rounding of a gap and of the moves (of 1e-17 m there).
constexpr btScalar kBoundMargin = 1e-9;

// Lower bound on the distance between the cores of a and b: the gap between a's lowest and b's
// highest point along the unit axis n (pointing from b towards a, as GJK's axis does).
btScalar Gap(const btConvexShape* a, const btTransform& Xa, const btConvexShape* b,
             const btTransform& Xb, const btVector3& n) {
  const btVector3 pa = Xa(a->localGetSupportVertexWithoutMarginNonVirtual(-n * Xa.getBasis()));
  const btVector3 pb = Xb(b->localGetSupportVertexWithoutMarginNonVirtual(n * Xb.getBasis()));
  return (pa - pb).dot(n);
}

// A bound on the distance of any point of s's core (and margin) from its frame's origin: the
// farthest corner of its local box.
btScalar Radius(const btConvexShape* s) {
  btTransform identity;
  identity.setIdentity();
  btVector3 lo, hi;
  s->getAabb(identity, lo, hi);
  return btVector3(btMax(btFabs(lo.x()), btFabs(hi.x())), btMax(btFabs(lo.y()), btFabs(hi.y())),
                   btMax(btFabs(lo.z()), btFabs(hi.z())))
      .length();
}

// What the bound needs of a pose X0 along the unit axis n: n . t0 and R0^T n.
struct AlongAxis {
  btScalar nt;
  btScalar rn[3];
  void Set(const btTransform& X0, const btVector3& n) {
    nt = n.dot(X0.getOrigin());
    const btVector3 v = n * X0.getBasis();
    rn[0] = v.x(), rn[1] = v.y(), rn[2] = v.z();
  }
  // How far any point within `radius` of the frame's origin moved along n from X0 to X: at most
  // |n . (t - t0)| + |R^T n - R0^T n| radius (an upper bound, see the header).
  btScalar Moved(const btTransform& X, const btVector3& n, btScalar radius) const {
    const btVector3 v = n * X.getBasis();
    const btVector3 d(v.x() - rn[0], v.y() - rn[1], v.z() - rn[2]);
    return btFabs(n.dot(X.getOrigin()) - nt) + d.length() * radius;
  }
};

struct NoPoints : btDiscreteCollisionDetectorInterface::Result {
  void setShapeIdentifiersA(int, int) override {}
  void setShapeIdentifiersB(int, int) override {}
  void addContactPoint(const btVector3&, const btVector3&, btScalar) override {}
};

class Algorithm : public btActivatingCollisionAlgorithm {
 public:
  Algorithm(const btCollisionAlgorithmConstructionInfo& ci, const btCollisionObjectWrapper* a,
            const btCollisionObjectWrapper* b, btConvexPenetrationDepthSolver* pd,
            SeparationCounts* counts)
      : btActivatingCollisionAlgorithm(ci, a, b),
        manifold_(ci.m_manifold),
        pd_(pd),
        counts_(counts) {}

  ~Algorithm() override {
    if (bullet_) {
      bullet_->~btConvexConvexAlgorithm();
      m_dispatcher->freeCollisionAlgorithm(bullet_);
    }
    if (own_manifold_ && manifold_) m_dispatcher->releaseManifold(manifold_);
  }

  void processCollision(const btCollisionObjectWrapper* a, const btCollisionObjectWrapper* b,
                        const btDispatcherInfo& info, btManifoldResult* out) override {
    ++counts_->calls;
    // As btConvexConvexAlgorithm: the manifold is made at the first call, in the same order.
    if (!manifold_) {
      manifold_ = m_dispatcher->getNewManifold(a->getCollisionObject(), b->getCollisionObject());
      own_manifold_ = true;
    }
    out->setPersistentManifold(manifold_);
    if (manifold_->getNumContacts() == 0) {
      const auto* sa = static_cast<const btConvexShape*>(a->getCollisionShape());
      const auto* sb = static_cast<const btConvexShape*>(b->getCollisionShape());
      const btTransform& Xa = a->getWorldTransform();
      const btTransform& Xb = b->getWorldTransform();
      const btScalar margins = sa->getMarginNonVirtual() + sb->getMarginNonVirtual();
      // A point is kept only at a distance (cores' distance less the margins) at most this.
      const btScalar limit = margins + manifold_->getContactBreakingThreshold() +
                             out->m_closestPointDistanceThreshold + kSafety;
      if (has_axis_) {
        const btScalar bound =
            gap_ - at_a_.Moved(Xa, axis_, radius_a_) - at_b_.Moved(Xb, axis_, radius_b_);
        if (bound > limit + kBoundMargin) {
          ++counts_->cached_apart;
          ++counts_->moved_little;
          return;  // nothing to add, and an empty manifold has nothing to refresh
        }
        const btScalar gap = Gap(sa, Xa, sb, Xb, axis_);
        if (gap > limit) {
          Keep(gap, Xa, Xb, sa, sb);
          ++counts_->cached_apart;
          return;
        }
      }
      // GJK, stopped (as Bullet's is) as soon as an axis shows the cores farther apart than the
      // limit; no penetration solver, since a pair that close goes to Bullet below.
      btVoronoiSimplexSolver simplex;
      btGjkPairDetector gjk(sa, sb, &simplex, nullptr);
      if (has_axis_) gjk.setCachedSeparatingAxis(axis_);
      btGjkPairDetector::ClosestPointInput input;
      input.m_transformA = Xa;
      input.m_transformB = Xb;
      input.m_maximumDistanceSquared = limit * limit;
      NoPoints none;
      gjk.getClosestPoints(input, none, nullptr);
      btVector3 v = gjk.getCachedSeparatingAxis();
      const btScalar l2 = v.length2();
      if (l2 > SIMD_EPSILON * SIMD_EPSILON) {
        v /= btSqrt(l2);
        const btScalar gap = Gap(sa, Xa, sb, Xb, v);
        if (gap > limit) {
          axis_ = v;
          has_axis_ = true;
          Keep(gap, Xa, Xb, sa, sb);
          ++counts_->found_apart;
          return;
        }
      }
      has_axis_ = false;
    }
    ++counts_->bullet;
    Bullet()->processCollision(a, b, info, out);
    if (own_manifold_) out->refreshContactPoints();
  }

  // Bullet's, from an algorithm of its own: this pair's is made only by processCollision, on the
  // pair's manifold (continuous dispatch is not used by the world; the answer keeps no state).
  btScalar calculateTimeOfImpact(btCollisionObject* a, btCollisionObject* b,
                                 const btDispatcherInfo& info, btManifoldResult* out) override {
    btCollisionAlgorithmConstructionInfo ci(m_dispatcher, 1);
    btConvexConvexAlgorithm bullet(nullptr, ci, nullptr, nullptr, pd_, kPerturbationIterations,
                                   kPerturbationThreshold);
    return bullet.calculateTimeOfImpact(a, b, info, out);
  }

  void getAllContactManifolds(btManifoldArray& manifolds) override {
    if (manifold_ && own_manifold_) manifolds.push_back(manifold_);
  }

 private:
  // Bullet's algorithm on this pair's manifold (it neither owns nor refreshes it; see above).
  // Called only once the manifold exists.
  btConvexConvexAlgorithm* Bullet() {
    if (!bullet_) {
      btCollisionAlgorithmConstructionInfo ci(m_dispatcher, 1);
      ci.m_manifold = manifold_;
      void* mem = m_dispatcher->allocateCollisionAlgorithm(sizeof(btConvexConvexAlgorithm));
      bullet_ = new (mem) btConvexConvexAlgorithm(manifold_, ci, nullptr, nullptr, pd_,
                                                  kPerturbationIterations, kPerturbationThreshold);
    }
    return bullet_;
  }

  // Keeps the gap found along the axis and what the bound needs of the poses it was found at.
  void Keep(btScalar gap, const btTransform& Xa, const btTransform& Xb, const btConvexShape* sa,
            const btConvexShape* sb) {
    if (radius_a_ < 0) {
      radius_a_ = Radius(sa);
      radius_b_ = Radius(sb);
    }
    gap_ = gap;
    at_a_.Set(Xa, axis_);
    at_b_.Set(Xb, axis_);
  }

  btPersistentManifold* manifold_ = nullptr;
  bool own_manifold_ = false;
  bool has_axis_ = false;
  btVector3 axis_{0, 0, 1};
  // Set with the axis: the gap along it, the two poses along it, the cores' radii (-1: not yet).
  btScalar gap_ = 0;
  AlongAxis at_a_{}, at_b_{};
  btScalar radius_a_ = -1, radius_b_ = -1;
  btConvexPenetrationDepthSolver* pd_;
  btConvexConvexAlgorithm* bullet_ = nullptr;
  SeparationCounts* counts_;
};

struct CreateFunc : btCollisionAlgorithmCreateFunc {
  CreateFunc(btConvexPenetrationDepthSolver* pd, SeparationCounts* counts)
      : pd(pd), counts(counts) {}
  btCollisionAlgorithm* CreateCollisionAlgorithm(btCollisionAlgorithmConstructionInfo& ci,
                                                 const btCollisionObjectWrapper* a,
                                                 const btCollisionObjectWrapper* b) override {
    void* mem = ci.m_dispatcher1->allocateCollisionAlgorithm(sizeof(Algorithm));
    return new (mem) Algorithm(ci, a, b, pd, counts);
  }
  btConvexPenetrationDepthSolver* pd;
  SeparationCounts* counts;
};

}  // namespace

struct SeparationCache::Impl {
  // Bullet's default configuration uses the EPA solver for convex-convex penetration.
  btGjkEpaPenetrationDepthSolver pd;
  SeparationCounts counts;
  CreateFunc create{&pd, &counts};
};

SeparationCache::SeparationCache() : impl_(std::make_unique<Impl>()) {}
SeparationCache::~SeparationCache() = default;

void SeparationCache::Register(btCollisionConfiguration& config,
                               btCollisionDispatcher& dispatcher) {
  // The dispatcher's pool hands out blocks of its element size without checking the size asked
  // for (192 bytes in the default configuration, in double precision).
  const int block = config.getCollisionAlgorithmPool()->getElementSize();
  if (block < static_cast<int>(sizeof(Algorithm))) {
    throw std::logic_error("separation cache: the collision algorithm pool's blocks (" +
                           std::to_string(block) + " bytes) cannot hold its algorithm (" +
                           std::to_string(sizeof(Algorithm)) + " bytes)");
  }
  const btCollisionAlgorithmCreateFunc* convex_convex = config.getCollisionAlgorithmCreateFunc(
      CONVEX_HULL_SHAPE_PROXYTYPE, CONVEX_HULL_SHAPE_PROXYTYPE);
  const int types[] = {BOX_SHAPE_PROXYTYPE, CYLINDER_SHAPE_PROXYTYPE, SPHERE_SHAPE_PROXYTYPE,
                       CONVEX_HULL_SHAPE_PROXYTYPE};
  for (int i : types) {
    for (int j : types) {
      if (config.getCollisionAlgorithmCreateFunc(i, j) != convex_convex) continue;
      dispatcher.registerCollisionCreateFunc(i, j, &impl_->create);
    }
  }
}

const SeparationCounts& SeparationCache::counts() const { return impl_->counts; }

}  // namespace dbp::sim::internal
