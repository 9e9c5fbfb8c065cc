#include "dbp/sim/world.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <random>
#include <sstream>
#include <stdexcept>

#include <btBulletDynamicsCommon.h>
#include <BulletDynamics/Featherstone/btMultiBodyConstraintSolver.h>
#include <BulletDynamics/Featherstone/btMultiBodyDynamicsWorld.h>

#include "dbp/check.h"
#include "separation_cache.h"

static_assert(sizeof(btScalar) == 8, "dbp::sim needs double-precision Bullet (bullet-float64)");

namespace dbp::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;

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
void CheckIntRange(const std::string& field, int64_t v, int64_t lo, int64_t hi) {
  if (v < lo || v > hi) {
    throw std::invalid_argument(field + " = " + std::to_string(v) + " is outside [" +
                                std::to_string(lo) + ", " + std::to_string(hi) + "]");
  }
}

std::atomic<uint64_t> g_counter{1};
uint64_t NextUnique() { return g_counter.fetch_add(1); }

// Uniform in [0, 1) from the top 53 bits: the same on every standard library.
double Uniform(std::mt19937_64& rng) { return (rng() >> 11) * (1.0 / 9007199254740992.0); }

uint64_t SplitMix(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

// Uniformly distributed rotation (Shoemake 1992).
Eigen::Quaterniond RandomRotation(std::mt19937_64& rng) {
  const double u1 = Uniform(rng), u2 = Uniform(rng), u3 = Uniform(rng);
  const double a = std::sqrt(1.0 - u1), b = std::sqrt(u1);
  return Eigen::Quaterniond(b * std::cos(2 * kPi * u3), a * std::sin(2 * kPi * u2),
                            a * std::cos(2 * kPi * u2), b * std::sin(2 * kPi * u3))
      .normalized();
}

btTransform ToBt(const Eigen::Isometry3d& X) {
  const Eigen::Matrix3d& R = X.linear();
  btMatrix3x3 m(R(0, 0), R(0, 1), R(0, 2), R(1, 0), R(1, 1), R(1, 2), R(2, 0), R(2, 1), R(2, 2));
  return btTransform(m, btVector3(X.translation().x(), X.translation().y(), X.translation().z()));
}
Eigen::Isometry3d FromBt(const btTransform& t) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  const btMatrix3x3& m = t.getBasis();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) X.linear()(r, c) = m[r][c];
  }
  X.translation() = Eigen::Vector3d(t.getOrigin().x(), t.getOrigin().y(), t.getOrigin().z());
  return X;
}
Eigen::Vector3d FromBt(const btVector3& v) { return Eigen::Vector3d(v.x(), v.y(), v.z()); }
btVector3 ToBt(const Eigen::Vector3d& v) { return btVector3(v.x(), v.y(), v.z()); }

// The Bullet shape of one object type, with the centre-of-mass frame B it is expressed in.
struct ObjectShape {
  std::vector<std::unique_ptr<btCollisionShape>> children;
  std::unique_ptr<btCollisionShape> root;
  Eigen::Isometry3d X_OB = Eigen::Isometry3d::Identity();
  btVector3 inertia{0, 0, 0};
  double mass = 0.0;
  std::vector<Eigen::Vector3d> vertices_O;  // surface vertices, for placement bounds
  double bounding_radius = 0.0;             // about the object-frame origin
};

std::unique_ptr<btCollisionShape> MakePartShape(const ShapePart& part, double margin,
                                                Eigen::Vector3d* centroid_P) {
  *centroid_P = Eigen::Vector3d::Zero();
  switch (part.kind) {
    case PartKind::kBox: {
      auto s = std::make_unique<btBoxShape>(ToBt(part.size_m / 2.0));
      s->setMargin(margin);
      return s;
    }
    case PartKind::kCylinder: {
      const double r = part.size_m.x() / 2.0;
      auto s = std::make_unique<btCylinderShapeZ>(btVector3(r, r, part.size_m.z() / 2.0));
      s->setMargin(margin);
      return s;
    }
    case PartKind::kSphere:
      return std::make_unique<btSphereShape>(part.size_m.x() / 2.0);
    case PartKind::kConvexHull: {
      // Shrink the faces by the margin (Bullet adds it back outside), and centre the points on
      // the hull's centroid so that the compound's mass properties come out right.
      const TriangleMesh full = ConvexHull(part.points_m);
      double six_v = 0.0;
      Eigen::Vector3d c = Eigen::Vector3d::Zero();
      for (const auto& t : full.triangles) {
        const Eigen::Vector3d &a = full.vertices_m[t[0]], &b = full.vertices_m[t[1]],
                              &d = full.vertices_m[t[2]];
        const double w = a.dot(b.cross(d));
        six_v += w;
        c += w * (a + b + d) / 4.0;
      }
      c /= six_v;
      *centroid_P = c;
      const TriangleMesh shrunk = margin > 0 ? ConvexHull(part.points_m, margin) : full;
      auto s = std::make_unique<btConvexHullShape>();
      for (const auto& v : shrunk.vertices_m) s->addPoint(ToBt(v - c), false);
      s->recalcLocalAabb();
      s->setMargin(margin);
      return s;
    }
  }
  DBP_CHECK_MSG(false, "unknown part kind");
}

std::unique_ptr<ObjectShape> BuildShape(const ObjectType& type, double margin) {
  auto shape = std::make_unique<ObjectShape>();
  shape->mass = type.mass_kg;
  const TriangleMesh mesh = Triangulate(type);
  shape->vertices_O = mesh.vertices_m;
  for (const auto& v : mesh.vertices_m) {
    shape->bounding_radius = std::max(shape->bounding_radius, v.norm());
  }
  std::vector<Eigen::Isometry3d> X_OC;  // child frames in O
  std::vector<double> volumes;
  for (const auto& part : type.parts) {
    Eigen::Vector3d c;
    shape->children.push_back(MakePartShape(part, margin, &c));
    Eigen::Isometry3d X = part.X_OP;
    X.translation() += part.X_OP.linear() * c;
    X_OC.push_back(X);
    volumes.push_back(part.Volume());
  }
  double total_volume = 0.0;
  for (double v : volumes) total_volume += v;
  const bool single = type.parts.size() == 1 && X_OC[0].isApprox(Eigen::Isometry3d::Identity(), 0);
  if (single) {
    shape->root = std::move(shape->children[0]);
    shape->children.clear();
    shape->root->calculateLocalInertia(shape->mass, shape->inertia);
    return shape;
  }
  // A compound whose children sit in the principal-axis frame B of the whole body.
  btCompoundShape staging(false);
  std::vector<btScalar> masses;
  for (size_t i = 0; i < shape->children.size(); ++i) {
    staging.addChildShape(ToBt(X_OC[i]), shape->children[i].get());
    masses.push_back(shape->mass * volumes[i] / total_volume);
  }
  btTransform principal;
  btVector3 inertia;
  staging.calculatePrincipalAxisTransform(masses.data(), principal, inertia);
  shape->X_OB = FromBt(principal);
  auto compound = std::make_unique<btCompoundShape>(false, static_cast<int>(X_OC.size()));
  for (size_t i = 0; i < shape->children.size(); ++i) {
    compound->addChildShape(ToBt(shape->X_OB.inverse() * X_OC[i]), shape->children[i].get());
  }
  compound->setMargin(margin);
  shape->inertia = inertia;
  shape->root = std::move(compound);
  return shape;
}


// A rotated rectangle in the xy plane.
struct Footprint {
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  Eigen::Vector2d half = Eigen::Vector2d::Zero();
  double yaw = 0.0;
};

// Separating-axis test of two rotated rectangles.
bool Overlap(const Footprint& a, const Footprint& b) {
  const Eigen::Matrix2d Ra = Eigen::Rotation2Dd(a.yaw).toRotationMatrix();
  const Eigen::Matrix2d Rb = Eigen::Rotation2Dd(b.yaw).toRotationMatrix();
  const Eigen::Vector2d d = b.centre - a.centre;
  for (const Eigen::Vector2d axis : {Ra.col(0), Ra.col(1), Rb.col(0), Rb.col(1)}) {
    const double ra = a.half.x() * std::abs(axis.dot(Ra.col(0))) +
                      a.half.y() * std::abs(axis.dot(Ra.col(1)));
    const double rb = b.half.x() * std::abs(axis.dot(Rb.col(0))) +
                      b.half.y() * std::abs(axis.dot(Rb.col(1)));
    if (std::abs(d.dot(axis)) > ra + rb) return false;
  }
  return true;
}

// Area of the convex hull of 2-D points (gift wrapping is enough for a few hundred points).
double HullArea(std::vector<Eigen::Vector2d> pts) {
  if (pts.size() < 3) return 0.0;
  std::sort(pts.begin(), pts.end(), [](const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    return a.x() < b.x() || (a.x() == b.x() && a.y() < b.y());
  });
  auto cross = [](const Eigen::Vector2d& o, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    return (a.x() - o.x()) * (b.y() - o.y()) - (a.y() - o.y()) * (b.x() - o.x());
  };
  std::vector<Eigen::Vector2d> hull(2 * pts.size());
  size_t k = 0;
  for (size_t i = 0; i < pts.size(); ++i) {  // Andrew's monotone chain
    while (k >= 2 && cross(hull[k - 2], hull[k - 1], pts[i]) <= 0) --k;
    hull[k++] = pts[i];
  }
  for (size_t i = pts.size() - 1, t = k + 1; i > 0; --i) {
    while (k >= t && cross(hull[k - 2], hull[k - 1], pts[i - 1]) <= 0) --k;
    hull[k++] = pts[i - 1];
  }
  hull.resize(k - 1);
  double area = 0.0;
  for (size_t i = 0; i < hull.size(); ++i) {
    const auto& p = hull[i];
    const auto& q = hull[(i + 1) % hull.size()];
    area += p.x() * q.y() - q.x() * p.y();
  }
  return std::abs(area) / 2.0;
}

// The axis-aligned orientations (upright, on either side, upside down) in which the object rests
// on a flat face (at least 1 cm^2 within 0.5 mm of its lowest point) with its centre of mass
// above that face: a lying can or a ball would roll away. Never empty (upright if none is).
// A resting orientation and the height of the centre of mass above the support in it.
struct Rest {
  Eigen::Matrix3d R;
  double com_height;
};

std::vector<Rest> StableRests(const ObjectShape& shape) {
  std::vector<Eigen::Matrix3d> candidates = {
      Eigen::Matrix3d::Identity(),
      Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitX()).toRotationMatrix(),
      Eigen::AngleAxisd(-kPi / 2, Eigen::Vector3d::UnitX()).toRotationMatrix(),
      Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitY()).toRotationMatrix(),
      Eigen::AngleAxisd(-kPi / 2, Eigen::Vector3d::UnitY()).toRotationMatrix(),
      Eigen::AngleAxisd(kPi, Eigen::Vector3d::UnitX()).toRotationMatrix()};
  std::vector<Rest> stable;
  for (const Eigen::Matrix3d& R : candidates) {
    double low = 1e9;
    for (const auto& v : shape.vertices_O) low = std::min(low, (R * v).z());
    std::vector<Eigen::Vector2d> support;
    for (const auto& v : shape.vertices_O) {
      const Eigen::Vector3d p = R * v;
      if (p.z() < low + 5e-4) support.push_back(p.head<2>());
    }
    const Eigen::Vector3d com3 = R * shape.X_OB.translation();
    const Eigen::Vector2d com = com3.head<2>();
    const Rest rest{R, com3.z() - low};
    if (HullArea(support) < 1e-4) {
      // A line of support at least 1 cm long (a can or a marker on its side) holds when the
      // centre of mass is over it, 2 mm inside its ends and within 1 mm of it.
      Eigen::Vector2d a = support.empty() ? Eigen::Vector2d::Zero() : support.front(), b = a;
      for (const auto& p : support) {
        for (const auto& q : support) {
          if ((p - q).norm() > (a - b).norm()) {
            a = p;
            b = q;
          }
        }
      }
      const double length = (b - a).norm();
      if (length < 0.01) continue;
      const Eigen::Vector2d u = (b - a) / length;
      const double along = u.dot(com - a);
      const double across = std::abs(u.x() * (com - a).y() - u.y() * (com - a).x());
      if (along > 0.002 && along < length - 0.002 && across < 0.001) stable.push_back(rest);
      continue;
    }
    // The centre of mass over the support's bounding box, 2 mm inside it.
    Eigen::AlignedBox2d sb;
    for (const auto& p : support) sb.extend(p);
    if ((com.array() > sb.min().array() + 0.002).all() &&
        (com.array() < sb.max().array() - 0.002).all()) {
      stable.push_back(rest);
    }
  }
  if (stable.empty()) {
    double low = 1e9;
    for (const auto& v : shape.vertices_O) low = std::min(low, v.z());
    stable.push_back({Eigen::Matrix3d::Identity(), shape.X_OB.translation().z() - low});
  }
  return stable;
}
}  // namespace

// ---------------------------------------------------------------------------------------------
// Options.

const char* ToString(ContainerSpec::Kind kind) {
  switch (kind) {
    case ContainerSpec::Kind::kBox: return "box";
    case ContainerSpec::Kind::kTable: return "table";
  }
  return "unknown";
}

const char* ToString(SettleOptions::Criterion criterion) {
  switch (criterion) {
    case SettleOptions::Criterion::kMotion:
      return "motion";
    case SettleOptions::Criterion::kSpeed:
      return "speed";
  }
  return "unknown";
}

const char* ToString(DropOptions::Mode mode) {
  switch (mode) {
    case DropOptions::Mode::kPile: return "pile";
    case DropOptions::Mode::kLayer: return "layer";
  }
  return "unknown";
}

void ContainerSpec::Validate() const {
  CheckRange("container.inner_size_m[0]", inner_size_m.x(), 0.0, 5.0, true);
  CheckRange("container.inner_size_m[1]", inner_size_m.y(), 0.0, 5.0, true);
  if (kind == Kind::kBox) {
    CheckRange("container.inner_size_m[2]", inner_size_m.z(), 0.0, 5.0, true);
  } else {
    CheckRange("container.inner_size_m[2]", inner_size_m.z(), 0.0, 0.0);
  }
  CheckRange("container.wall_thickness_m", wall_thickness_m, 0.001, 0.1);
  CheckRange("container.floor_thickness_m", floor_thickness_m, 0.001, 0.1);
  CheckRange("container.friction", friction, 0.0, 10.0);
  CheckRange("container.ground_size_m[0]", ground_size_m.x(), 0.0, 20.0);
  CheckRange("container.ground_size_m[1]", ground_size_m.y(), 0.0, 20.0);
  const bool ground = ground_size_m.x() > 0 && ground_size_m.y() > 0;
  const double wall = kind == Kind::kBox ? 2 * wall_thickness_m : 0.0;
  if (kind == Kind::kTable && !ground) {
    throw std::invalid_argument("container.ground_size_m = [" + Num(ground_size_m.x()) + ", " +
                                Num(ground_size_m.y()) +
                                "]: a table needs a top (both entries > 0)");
  }
  if (ground) {
    for (int k = 0; k < 2; ++k) {
      if (ground_size_m[k] < inner_size_m[k] + wall) {
        throw std::invalid_argument("container.ground_size_m[" + std::to_string(k) +
                                    "] = " + Num(ground_size_m[k]) +
                                    " is smaller than the container (" +
                                    Num(inner_size_m[k] + wall) + " m)");
      }
    }
  }
}

Eigen::AlignedBox3d ContainerSpec::Interior() const {
  const Eigen::Vector3d h(inner_size_m.x() / 2, inner_size_m.y() / 2, 0.0);
  const double top = kind == Kind::kBox ? inner_size_m.z() : 0.0;
  return Eigen::AlignedBox3d(Eigen::Vector3d(-h.x(), -h.y(), 0.0),
                             Eigen::Vector3d(h.x(), h.y(), top));
}

std::vector<ShapePart> ContainerParts(const ContainerSpec& c) {
  c.Validate();
  std::vector<ShapePart> parts;
  auto box = [&parts](const Eigen::Vector3d& size, const Eigen::Vector3d& centre) {
    ShapePart p;
    p.kind = PartKind::kBox;
    p.size_m = size;
    p.X_OP.translation() = centre;
    parts.push_back(p);
  };
  const double lx = c.inner_size_m.x(), ly = c.inner_size_m.y();
  const double t = c.wall_thickness_m, tf = c.floor_thickness_m;
  if (c.kind == ContainerSpec::Kind::kTable) {
    box({c.ground_size_m.x(), c.ground_size_m.y(), tf}, {0, 0, -tf / 2});
    return parts;
  }
  const double h = c.inner_size_m.z();
  box({lx + 2 * t, ly + 2 * t, tf}, {0, 0, -tf / 2});
  box({lx + 2 * t, t, h}, {0, ly / 2 + t / 2, h / 2});
  box({lx + 2 * t, t, h}, {0, -ly / 2 - t / 2, h / 2});
  box({t, ly, h}, {lx / 2 + t / 2, 0, h / 2});
  box({t, ly, h}, {-lx / 2 - t / 2, 0, h / 2});
  if (c.ground_size_m.x() > 0 && c.ground_size_m.y() > 0) {
    const double g = 0.02;
    box({c.ground_size_m.x(), c.ground_size_m.y(), g}, {0, 0, -tf - g / 2});
  }
  return parts;
}

void PhysicsOptions::Validate() const {
  CheckRange("physics.time_step_s", time_step_s, 1e-4, 0.02);
  CheckIntRange("physics.solver_iterations", solver_iterations, 1, 1000);
  CheckRange("physics.gravity_z_mps2", gravity_z_mps2, -1000.0, 0.0);
  CheckRange("physics.margin_m", margin_m, 0.0, 0.01);
}

void SettleOptions::Validate() const {
  CheckRange("settle.max_linear_speed_mps", max_linear_speed_mps, 0.0, 1.0, true);
  CheckRange("settle.max_angular_speed_radps", max_angular_speed_radps, 0.0, 10.0, true);
  CheckIntRange("settle.quiet_steps", quiet_steps, 1, 10000);
  CheckRange("settle.timeout_s", timeout_s, 0.0, 600.0, true);
  CheckRange("settle.escape_margin_m", escape_margin_m, 0.0, 1.0);
  CheckRange("settle.linear_damping", linear_damping, 0.0, 1.0);
  CheckRange("settle.angular_damping", angular_damping, 0.0, 1.0);
}

void DropOptions::Validate() const {
  CheckIntRange("drop.batch_size", batch_size, 1, 10000);
  CheckRange("drop.drop_gap_m", drop_gap_m, 0.0, 2.0);
  CheckIntRange("drop.steps_between_batches", steps_between_batches, 0, 100000);
  CheckRange("drop.wall_clearance_m", wall_clearance_m, 0.0, 1.0);
  CheckRange("drop.rest_height_tolerance", rest_height_tolerance, 0.0, 100.0);
}

void Scene::Validate() const {
  if (name.empty()) throw std::invalid_argument("scene.name is empty");
  container.Validate();
  CheckIntRange("scene.objects (count)", static_cast<int64_t>(objects.size()), 0, 65535);
  for (size_t i = 0; i < objects.size(); ++i) {
    try {
      objects[i].Validate();
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument("scene.objects[" + std::to_string(i) + "]: " + e.what());
    }
    // Bullet keeps a box's or cylinder's outer size by shrinking its core by the margin: a part
    // thinner than two margins has no core, and its contacts come out wrong.
    for (size_t k = 0; k < objects[i].parts.size(); ++k) {
      const ShapePart& part = objects[i].parts[k];
      if (part.kind != PartKind::kBox && part.kind != PartKind::kCylinder) continue;
      const double thinnest = part.size_m.minCoeff();
      if (thinnest < 2.0 * physics.margin_m) {
        throw std::invalid_argument(
            "scene.objects[" + std::to_string(i) + "] '" + objects[i].name + "': parts[" +
            std::to_string(k) + "] is " + Num(thinnest * 1000.0) +
            " mm thin, under twice physics.margin_m (" + Num(physics.margin_m * 1000.0) +
            " mm): the collision margin would swallow it");
      }
    }
  }
  camera.Validate();
  physics.Validate();
  settle.Validate();
  drop.Validate();
}

// ---------------------------------------------------------------------------------------------
// World.

struct World::Impl {
  Scene scene;
  uint64_t uid = NextUnique();
  uint64_t generation = NextUnique();
  int64_t steps = 0;

  // Shapes outlive dynamics worlds (they are shared by every rebuild).
  std::vector<std::unique_ptr<btCollisionShape>> container_children;
  std::unique_ptr<btCompoundShape> container_shape;
  std::vector<std::unique_ptr<ObjectShape>> shapes;

  std::unique_ptr<internal::SeparationCache> separation;  // outlives the dispatcher
  std::unique_ptr<btDefaultCollisionConfiguration> config;
  std::unique_ptr<btCollisionDispatcher> dispatcher;
  std::unique_ptr<btDbvtBroadphase> broadphase;
  std::unique_ptr<btMultiBodyConstraintSolver> solver;
  std::unique_ptr<btMultiBodyDynamicsWorld> dynamics;
  std::unique_ptr<btRigidBody> container_body;
  std::vector<std::unique_ptr<btRigidBody>> bodies;  // index i = object id 1 + i; null = absent
  std::vector<Eigen::Isometry3d> last_pose;          // X_WO when last seen

  std::unique_ptr<Camera> camera;

  void CheckId(int id) const {
    if (id < 1 || id > static_cast<int>(scene.objects.size())) {
      throw std::invalid_argument("object id " + std::to_string(id) + " is outside 1.." +
                                  std::to_string(scene.objects.size()));
    }
  }

  void CreateDynamicsWorld() {
    config = std::make_unique<btDefaultCollisionConfiguration>();
    dispatcher = std::make_unique<btCollisionDispatcher>(config.get());
    if (scene.physics.separation_cache) {
      separation = std::make_unique<internal::SeparationCache>();
      separation->Register(*config, *dispatcher);
    }
    broadphase = std::make_unique<btDbvtBroadphase>();
    solver = std::make_unique<btMultiBodyConstraintSolver>();
    dynamics = std::make_unique<btMultiBodyDynamicsWorld>(dispatcher.get(), broadphase.get(),
                                                          solver.get(), config.get());
    dynamics->setGravity(btVector3(0, 0, scene.physics.gravity_z_mps2));
    dynamics->getSolverInfo().m_numIterations = scene.physics.solver_iterations;

    btRigidBody::btRigidBodyConstructionInfo info(0.0, nullptr, container_shape.get());
    info.m_friction = scene.container.friction;
    info.m_restitution = 0.1;
    container_body = std::make_unique<btRigidBody>(info);
    container_body->setUserIndex(0);
    dynamics->addRigidBody(container_body.get());
  }

  void DestroyDynamicsWorld() {
    for (auto& b : bodies) {
      if (b) dynamics->removeRigidBody(b.get());
    }
    if (container_body) dynamics->removeRigidBody(container_body.get());
    dynamics.reset();
    container_body.reset();
    solver.reset();
    broadphase.reset();
    dispatcher.reset();
    config.reset();
    separation.reset();
  }

  void AddBody(int id, const Eigen::Isometry3d& X_WO, const Eigen::Vector3d& v,
               const Eigen::Vector3d& w) {
    const int i = id - 1;
    const ObjectType& type = scene.objects[i];
    const ObjectShape& shape = *shapes[i];
    btRigidBody::btRigidBodyConstructionInfo info(shape.mass, nullptr, shape.root.get(),
                                                  shape.inertia);
    info.m_friction = type.friction;
    info.m_rollingFriction = type.rolling_friction;
    info.m_spinningFriction = type.rolling_friction;
    info.m_restitution = type.restitution;
    info.m_startWorldTransform = ToBt(X_WO * shape.X_OB);
    auto body = std::make_unique<btRigidBody>(info);
    body->setUserIndex(id);
    body->setDamping(damping_linear, damping_angular);
    body->setLinearVelocity(ToBt(v));
    body->setAngularVelocity(ToBt(w));
    dynamics->addRigidBody(body.get());
    bodies[i] = std::move(body);
    last_pose[i] = X_WO;
    generation = NextUnique();
  }

  Eigen::Isometry3d Pose(int id) const {
    const int i = id - 1;
    if (!bodies[i]) return last_pose[i];
    return FromBt(bodies[i]->getWorldTransform()) * shapes[i]->X_OB.inverse();
  }

  bool Escaped(int id, double m) const {
    const btVector3& p = bodies[id - 1]->getWorldTransform().getOrigin();
    return !(std::abs(p.x()) <= scene.container.inner_size_m.x() / 2 + m &&
             std::abs(p.y()) <= scene.container.inner_size_m.y() / 2 + m && p.z() >= -m) ||
           !std::isfinite(p.x() + p.y() + p.z());
  }

  void Remove(int id) {
    auto& b = bodies[id - 1];
    if (!b) return;
    last_pose[id - 1] = Pose(id);
    dynamics->removeRigidBody(b.get());
    b.reset();
    generation = NextUnique();
  }

  std::vector<int> RemoveEscaped(double margin) {
    std::vector<int> out;
    for (int id = 1; id <= static_cast<int>(bodies.size()); ++id) {
      if (bodies[id - 1] && Escaped(id, margin)) {
        Remove(id);
        out.push_back(id);
      }
    }
    return out;
  }

  void Step(int n) {
    const double dt = scene.physics.time_step_s;
    for (int k = 0; k < n; ++k) {
      dynamics->stepSimulation(dt, 0, dt);
      ++steps;
    }
  }

  // Damping while settling (see SettleOptions); 0 and 0 restore the free bodies.
  void SetDamping(double linear, double angular) {
    damping_linear = linear;
    damping_angular = angular;
    for (auto& b : bodies) {
      if (b) b->setDamping(linear, angular);
    }
  }
  double damping_linear = 0.0, damping_angular = 0.0;

  void MaxSpeeds(double* v, double* w) const {
    *v = 0.0;
    *w = 0.0;
    for (const auto& b : bodies) {
      if (!b) continue;
      *v = std::max(*v, static_cast<double>(b->getLinearVelocity().length()));
      *w = std::max(*w, static_cast<double>(b->getAngularVelocity().length()));
    }
  }

  // Highest point of every present object, or `floor` if none is higher.
  double PileTop(double floor) const {
    double top = floor;
    for (const auto& b : bodies) {
      if (!b) continue;
      btVector3 lo, hi;
      b->getAabb(lo, hi);
      top = std::max(top, static_cast<double>(hi.z()));
    }
    return top;
  }
};

World::World(Scene scene) : impl_(std::make_unique<Impl>()) {
  scene.Validate();
  impl_->scene = std::move(scene);
  Impl& m = *impl_;
  const double margin = m.scene.physics.margin_m;
  m.container_shape = std::make_unique<btCompoundShape>(false);
  for (const ShapePart& part : ContainerParts(m.scene.container)) {
    auto box = std::make_unique<btBoxShape>(ToBt(part.size_m / 2.0));
    box->setMargin(margin);
    m.container_shape->addChildShape(ToBt(part.X_OP), box.get());
    m.container_children.push_back(std::move(box));
  }
  for (const ObjectType& type : m.scene.objects) m.shapes.push_back(BuildShape(type, margin));
  m.bodies.resize(m.scene.objects.size());
  m.last_pose.assign(m.scene.objects.size(), Eigen::Isometry3d::Identity());
  m.CreateDynamicsWorld();
}

World::~World() { impl_->DestroyDynamicsWorld(); }

const Scene& World::scene() const { return impl_->scene; }
const ContainerSpec& World::container() const { return impl_->scene.container; }
Eigen::AlignedBox3d World::ContainerInterior() const { return impl_->scene.container.Interior(); }

PopulateReport World::Populate(uint64_t seed) {
  const auto t0 = std::chrono::steady_clock::now();
  Impl& m = *impl_;
  PopulateReport report;
  std::mt19937_64 rng(SplitMix(seed ^ 0x706f70756c617465ull));
  std::vector<int> pending;
  for (int id = 1; id <= object_count(); ++id) {
    if (!m.bodies[id - 1]) pending.push_back(id);
  }
  const ContainerSpec& c = m.scene.container;
  const DropOptions& drop = m.scene.drop;
  m.SetDamping(m.scene.settle.linear_damping, m.scene.settle.angular_damping);
  const double hx = c.inner_size_m.x() / 2 - drop.wall_clearance_m;
  const double hy = c.inner_size_m.y() / 2 - drop.wall_clearance_m;
  std::vector<int> removed;

  if (drop.mode == DropOptions::Mode::kPile) {
    const double rim = c.kind == ContainerSpec::Kind::kBox ? c.inner_size_m.z() : 0.0;
    for (size_t start = 0; start < pending.size(); start += drop.batch_size) {
      const size_t end = std::min(pending.size(), start + drop.batch_size);
      const double base = m.PileTop(rim) + drop.drop_gap_m;
      struct Placed {
        Eigen::Vector3d p;
        double r;
      };
      std::vector<Placed> placed;
      for (size_t k = start; k < end; ++k) {
        const int id = pending[k];
        const double r = m.shapes[id - 1]->bounding_radius;
        const double rx = std::max(0.0, hx - r), ry = std::max(0.0, hy - r);
        Eigen::Vector3d p;
        bool free = false;
        for (int attempt = 0; attempt < 30 && !free; ++attempt) {
          p = Eigen::Vector3d((2 * Uniform(rng) - 1) * rx, (2 * Uniform(rng) - 1) * ry, base + r);
          free = std::all_of(placed.begin(), placed.end(), [&](const Placed& q) {
            return (q.p - p).norm() >= q.r + r;
          });
        }
        if (!free) {
          for (const auto& q : placed) p.z() = std::max(p.z(), q.p.z() + q.r + r);
        }
        placed.push_back({p, r});
        Eigen::Isometry3d X_WO = Eigen::Isometry3d::Identity();
        X_WO.linear() = RandomRotation(rng).toRotationMatrix();
        X_WO.translation() = p;
        m.AddBody(id, X_WO, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero());
        ++report.dropped;
      }
      if (end < pending.size()) {
        for (int s = 0; s < drop.steps_between_batches; ++s) {
          m.Step(1);
          ++report.drop_steps;
          for (int id : m.RemoveEscaped(m.scene.settle.escape_margin_m)) removed.push_back(id);
        }
      }
    }
  } else {
    // One layer: a stable resting orientation, a random yaw, and a spot whose footprint (a
    // rotated rectangle) keeps clear of those placed before, where one can be found.
    std::vector<Footprint> footprints;
    for (int id = 1; id <= object_count(); ++id) {
      if (!m.bodies[id - 1]) continue;
      btVector3 lo, hi;
      m.bodies[id - 1]->getAabb(lo, hi);
      footprints.push_back({Eigen::Vector2d((lo.x() + hi.x()) / 2, (lo.y() + hi.y()) / 2),
                            Eigen::Vector2d((hi.x() - lo.x()) / 2, (hi.y() - lo.y()) / 2), 0.0});
    }
    constexpr double kGap = 0.005;  // between neighbouring footprints [m]
    // Orientations first, then placement from the largest footprint down: random sequential
    // placement jams early when the big ones come last.
    struct Item {
      int id;
      Eigen::Matrix3d R_rest;
      Eigen::AlignedBox3d box;
    };
    std::vector<Item> items;
    for (int id : pending) {
      const ObjectShape& shape = *m.shapes[id - 1];
      const std::vector<Rest> stable = StableRests(shape);
      double lowest = stable.front().com_height;
      for (const Rest& r : stable) lowest = std::min(lowest, r.com_height);
      // Only the low rests: the object lies as a hand puts it down in one layer.
      std::vector<Eigen::Matrix3d> rests;
      for (const Rest& r : stable) {
        if (r.com_height <= lowest * (1.0 + drop.rest_height_tolerance) + 1e-9) rests.push_back(r.R);
      }
      Item item{id, rests[std::min(rests.size() - 1,
                                   static_cast<size_t>(Uniform(rng) * rests.size()))],
                Eigen::AlignedBox3d()};
      for (const auto& v : shape.vertices_O) item.box.extend(item.R_rest * v);
      items.push_back(item);
    }
    std::stable_sort(items.begin(), items.end(), [](const Item& a, const Item& b) {
      return a.box.sizes().head<2>().prod() > b.box.sizes().head<2>().prod();
    });
    for (const Item& item : items) {
      const int id = item.id;
      const Eigen::Matrix3d& R_rest = item.R_rest;
      const Eigen::AlignedBox3d& box = item.box;
      // The footprint in the rest frame, then turned by the yaw.
      const Eigen::Vector2d c_rest = (box.min() + box.max()).head<2>() / 2;
      const Eigen::Vector2d half = (box.max() - box.min()).head<2>() / 2;
      Footprint best;
      bool free = false;
      for (int attempt = 0; attempt < 500 && !free; ++attempt) {
        const double yaw = 2 * kPi * Uniform(rng);
        const Eigen::Rotation2Dd turn(yaw);
        const Eigen::Vector2d ext = turn.toRotationMatrix().cwiseAbs() * half;  // AABB half
        const double rx = hx - ext.x(), ry = hy - ext.y();
        const double ux = Uniform(rng), uy = Uniform(rng);
        Footprint fp;
        fp.centre = Eigen::Vector2d(rx > 0 ? (2 * ux - 1) * rx : 0.0, ry > 0 ? (2 * uy - 1) * ry : 0.0);
        fp.half = half + Eigen::Vector2d::Constant(kGap / 2);
        fp.yaw = yaw;
        best = fp;
        free = std::none_of(footprints.begin(), footprints.end(),
                            [&](const Footprint& q) { return Overlap(q, fp); });
      }
      footprints.push_back(best);
      const Eigen::Matrix3d R =
          Eigen::AngleAxisd(best.yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix() * R_rest;
      Eigen::Isometry3d X_WO = Eigen::Isometry3d::Identity();
      X_WO.linear() = R;
      const Eigen::Vector2d origin =
          best.centre - Eigen::Rotation2Dd(best.yaw).toRotationMatrix() * c_rest;
      // Without a free spot the object goes above the highest one so far.
      const double bottom = free ? drop.drop_gap_m : m.PileTop(0.0) + drop.drop_gap_m;
      X_WO.translation() = Eigen::Vector3d(origin.x(), origin.y(), bottom - box.min().z());
      m.AddBody(id, X_WO, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero());
      ++report.dropped;
    }
  }
  report.settle = Settle();
  removed.insert(removed.end(), report.settle.removed_ids.begin(),
                 report.settle.removed_ids.end());
  std::sort(removed.begin(), removed.end());
  report.settle.removed_ids = removed;
  report.wall_time_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return report;
}

SettleReport World::Settle() { return Settle(impl_->scene.settle); }

SettleReport World::Settle(const SettleOptions& options) {
  options.Validate();
  const auto t0 = std::chrono::steady_clock::now();
  Impl& m = *impl_;
  SettleReport r;
  const double dt = m.scene.physics.time_step_s;
  const int64_t max_steps = static_cast<int64_t>(std::ceil(options.timeout_s / dt));
  m.SetDamping(options.linear_damping, options.angular_damping);
  const bool motion = options.criterion == SettleOptions::Criterion::kMotion;
  // kMotion: where each object's centre of mass and orientation were when the window began, and
  // the bounds of the window (the limits times its length).
  const double max_shift = options.max_linear_speed_mps * options.quiet_steps * dt;
  const double max_turn = options.max_angular_speed_radps * options.quiet_steps * dt;
  std::vector<btVector3> start_p(m.bodies.size());
  std::vector<btQuaternion> start_q(m.bodies.size());
  std::vector<int> outside;  // kMotion: the objects that started the current window
  const auto start_window = [&] {
    for (size_t i = 0; i < m.bodies.size(); ++i) {
      if (!m.bodies[i]) continue;
      start_p[i] = m.bodies[i]->getCenterOfMassPosition();
      start_q[i] = m.bodies[i]->getOrientation();
    }
  };
  const auto find_outside = [&] {
    outside.clear();
    for (size_t i = 0; i < m.bodies.size(); ++i) {
      const btRigidBody* b = m.bodies[i].get();
      if (!b) continue;
      const double shift = (b->getCenterOfMassPosition() - start_p[i]).length();
      const double cos_half = std::min(1.0, std::abs(double(b->getOrientation().dot(start_q[i]))));
      if (!(shift <= max_shift) || !(2.0 * std::acos(cos_half) <= max_turn)) {
        outside.push_back(static_cast<int>(i) + 1);
      }
    }
  };
  int quiet = 0;
  double v = 0.0, w = 0.0;
  m.MaxSpeeds(&v, &w);
  if (motion) start_window();
  if (PresentIds().empty()) {
    r.settled = true;
  }
  while (!r.settled && r.steps < max_steps) {
    m.Step(1);
    ++r.steps;
    for (int id : m.RemoveEscaped(options.escape_margin_m)) r.removed_ids.push_back(id);
    m.MaxSpeeds(&v, &w);
    if (motion) {
      find_outside();
      if (outside.empty()) {
        ++quiet;
      } else {
        quiet = 0;
        r.moving_ids = outside;
        start_window();
      }
    } else {
      quiet =
          (v < options.max_linear_speed_mps && w < options.max_angular_speed_radps) ? quiet + 1 : 0;
    }
    r.settled = quiet >= options.quiet_steps;
  }
  m.SetDamping(0.0, 0.0);
  if (r.settled) {
    r.moving_ids.clear();
  } else if (!motion) {
    for (int id : PresentIds()) {
      const btRigidBody& b = *m.bodies[id - 1];
      if (!(b.getLinearVelocity().length() < options.max_linear_speed_mps &&
            b.getAngularVelocity().length() < options.max_angular_speed_radps)) {
        r.moving_ids.push_back(id);
      }
    }
  } else {
    // Only the objects still present.
    r.moving_ids.erase(std::remove_if(r.moving_ids.begin(), r.moving_ids.end(),
                                      [&](int id) { return !m.bodies[id - 1]; }),
                       r.moving_ids.end());
  }
  r.sim_time_s = r.steps * dt;
  r.max_linear_speed_mps = v;
  r.max_angular_speed_radps = w;
  r.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

void World::Step(int steps) {
  if (steps < 0) throw std::invalid_argument("steps = " + std::to_string(steps) + " is negative");
  impl_->Step(steps);
}

std::vector<int> World::RemoveEscaped() {
  return impl_->RemoveEscaped(impl_->scene.settle.escape_margin_m);
}

btMultiBodyDynamicsWorld& World::dynamics_world() { return *impl_->dynamics; }
const btMultiBodyDynamicsWorld& World::dynamics_world() const { return *impl_->dynamics; }

int World::object_count() const { return static_cast<int>(impl_->scene.objects.size()); }

bool World::IsPresent(int id) const {
  impl_->CheckId(id);
  return impl_->bodies[id - 1] != nullptr;
}

std::vector<int> World::PresentIds() const {
  std::vector<int> ids;
  for (int id = 1; id <= object_count(); ++id) {
    if (impl_->bodies[id - 1]) ids.push_back(id);
  }
  return ids;
}

btRigidBody* World::object_body(int id) {
  impl_->CheckId(id);
  return impl_->bodies[id - 1].get();
}
const btRigidBody* World::object_body(int id) const {
  impl_->CheckId(id);
  return impl_->bodies[id - 1].get();
}

void World::RemoveObject(int id) {
  impl_->CheckId(id);
  impl_->Remove(id);
}

void World::PlaceObject(int id, const Eigen::Isometry3d& X_WO) {
  impl_->CheckId(id);
  if (!X_WO.matrix().allFinite()) {
    throw std::invalid_argument("PlaceObject: the pose of object " + std::to_string(id) +
                                " is not finite");
  }
  const Eigen::Matrix3d R = X_WO.linear();
  if (!(R.transpose() * R).isApprox(Eigen::Matrix3d::Identity(), 1e-6) || R.determinant() < 0) {
    throw std::invalid_argument("PlaceObject: the pose of object " + std::to_string(id) +
                                " is not a rigid transform");
  }
  impl_->Remove(id);
  impl_->AddBody(id, X_WO, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero());
}

Eigen::Isometry3d World::ObjectPose(int id) const {
  impl_->CheckId(id);
  return impl_->Pose(id);
}

ObjectState World::GetObjectState(int id) const {
  impl_->CheckId(id);
  ObjectState s;
  const btRigidBody* b = impl_->bodies[id - 1].get();
  s.present = b != nullptr;
  s.X_WO = impl_->Pose(id);
  if (b) {
    s.v_WB = FromBt(b->getLinearVelocity());
    s.w_WB = FromBt(b->getAngularVelocity());
  }
  return s;
}

WorldSnapshot World::Snapshot() const {
  WorldSnapshot snap;
  for (int id = 1; id <= object_count(); ++id) snap.objects.push_back(GetObjectState(id));
  return snap;
}

void World::Restore(const WorldSnapshot& snapshot) {
  if (static_cast<int>(snapshot.objects.size()) != object_count()) {
    throw std::invalid_argument("snapshot.objects has " + std::to_string(snapshot.objects.size()) +
                                " entries, the world " + std::to_string(object_count()));
  }
  for (size_t i = 0; i < snapshot.objects.size(); ++i) {
    const ObjectState& s = snapshot.objects[i];
    if (!s.X_WO.matrix().allFinite() || !s.v_WB.allFinite() || !s.w_WB.allFinite()) {
      throw std::invalid_argument("snapshot.objects[" + std::to_string(i) + "] is not finite");
    }
  }
  Impl& m = *impl_;
  m.DestroyDynamicsWorld();
  for (auto& b : m.bodies) b.reset();
  m.CreateDynamicsWorld();
  for (int id = 1; id <= object_count(); ++id) {
    const ObjectState& s = snapshot.objects[id - 1];
    m.last_pose[id - 1] = s.X_WO;
    if (s.present) m.AddBody(id, s.X_WO, s.v_WB, s.w_WB);
  }
  m.generation = NextUnique();
}

void World::Rebuild() { Restore(Snapshot()); }

Frame World::Render() {
  if (!impl_->camera) impl_->camera = std::make_unique<Camera>(impl_->scene.camera);
  return impl_->camera->Render(*this);
}

uint64_t World::generation() const { return impl_->generation; }
int64_t World::step_count() const { return impl_->steps; }
uint64_t World::uid() const { return impl_->uid; }

}  // namespace dbp::sim
