#include "dbp/sim/catalogue.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include <LinearMath/btConvexHullComputer.h>

namespace dbp::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;

std::string Num(double v) {
  std::ostringstream os;
  os.precision(10);
  os << v;
  return os.str();
}

[[noreturn]] void Bad(const std::string& where, const std::string& field, const std::string& what) {
  throw std::invalid_argument(where + ": " + field + " " + what);
}

void CheckRange(const std::string& where, const std::string& field, double v, double lo,
                double hi, bool lo_open = false) {
  const bool ok = std::isfinite(v) && (lo_open ? v > lo : v >= lo) && v <= hi;
  if (!ok) {
    Bad(where, field,
        "= " + Num(v) + " is outside " + (lo_open ? "(" : "[") + Num(lo) + ", " + Num(hi) + "]");
  }
}

double SignedVolume(const TriangleMesh& mesh) {
  double six_v = 0.0;
  for (const auto& t : mesh.triangles) {
    six_v += mesh.vertices_m[t[0]].dot(mesh.vertices_m[t[1]].cross(mesh.vertices_m[t[2]]));
  }
  return six_v / 6.0;
}

// Sides n of a regular polygon whose vertices sit at 2r / (1 + cos(pi/n)): its edge midpoints are
// then as far inside the circle as its vertices are outside, r tan^2(pi / 2n) <= err.
int SidesFor(double radius, double err) {
  const double n = kPi / (2.0 * std::atan(std::sqrt(err / radius)));
  return std::clamp(static_cast<int>(std::ceil(n)), 8, 512);
}
double VertexRadius(double radius, int sides) {
  return 2.0 * radius / (1.0 + std::cos(kPi / sides));
}

TriangleMesh BoxMesh(const Eigen::Vector3d& size) {
  TriangleMesh m;
  const Eigen::Vector3d h = size / 2.0;
  for (int i = 0; i < 8; ++i) {
    m.vertices_m.emplace_back((i & 1) ? h.x() : -h.x(), (i & 2) ? h.y() : -h.y(),
                              (i & 4) ? h.z() : -h.z());
  }
  // Each face as two triangles, counter-clockwise from outside.
  const int faces[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                           {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& f : faces) {
    m.triangles.emplace_back(f[0], f[1], f[2]);
    m.triangles.emplace_back(f[0], f[2], f[3]);
  }
  return m;
}

TriangleMesh CylinderMesh(double radius, double length, double err) {
  TriangleMesh m;
  const int n = SidesFor(radius, err);
  const double rv = VertexRadius(radius, n);
  const double hz = length / 2.0;
  for (int i = 0; i < n; ++i) {
    const double a = 2.0 * kPi * i / n;
    m.vertices_m.emplace_back(rv * std::cos(a), rv * std::sin(a), -hz);
    m.vertices_m.emplace_back(rv * std::cos(a), rv * std::sin(a), hz);
  }
  const int bottom = static_cast<int>(m.vertices_m.size());
  m.vertices_m.emplace_back(0.0, 0.0, -hz);
  const int top = bottom + 1;
  m.vertices_m.emplace_back(0.0, 0.0, hz);
  for (int i = 0; i < n; ++i) {
    const int j = (i + 1) % n;
    const int b0 = 2 * i, t0 = 2 * i + 1, b1 = 2 * j, t1 = 2 * j + 1;
    m.triangles.emplace_back(b0, b1, t1);
    m.triangles.emplace_back(b0, t1, t0);
    m.triangles.emplace_back(bottom, b1, b0);
    m.triangles.emplace_back(top, t0, t1);
  }
  return m;
}

TriangleMesh SphereMesh(double radius, double err) {
  TriangleMesh m;
  // Latitude and longitude steps equal: 2 pi / n.
  int n = SidesFor(radius, err / 2.0);
  n += n % 2;
  const int rings = n / 2;
  const double rv = VertexRadius(radius, n);
  m.vertices_m.emplace_back(0.0, 0.0, -rv);
  for (int k = 1; k < rings; ++k) {
    const double polar = kPi * k / rings;  // from the south pole
    const double z = -rv * std::cos(polar), rr = rv * std::sin(polar);
    for (int i = 0; i < n; ++i) {
      const double a = 2.0 * kPi * i / n;
      m.vertices_m.emplace_back(rr * std::cos(a), rr * std::sin(a), z);
    }
  }
  const int north = static_cast<int>(m.vertices_m.size());
  m.vertices_m.emplace_back(0.0, 0.0, rv);
  auto at = [n](int ring, int i) { return 1 + (ring - 1) * n + (i % n); };
  for (int i = 0; i < n; ++i) {
    m.triangles.emplace_back(0, at(1, i + 1), at(1, i));
    m.triangles.emplace_back(north, at(rings - 1, i), at(rings - 1, i + 1));
  }
  for (int k = 1; k + 1 < rings; ++k) {
    for (int i = 0; i < n; ++i) {
      m.triangles.emplace_back(at(k, i), at(k, i + 1), at(k + 1, i + 1));
      m.triangles.emplace_back(at(k, i), at(k + 1, i + 1), at(k + 1, i));
    }
  }
  return m;
}

void Append(TriangleMesh& to, const TriangleMesh& from, const Eigen::Isometry3d& X) {
  const int base = static_cast<int>(to.vertices_m.size());
  for (const auto& v : from.vertices_m) to.vertices_m.push_back(X * v);
  for (const auto& t : from.triangles) to.triangles.emplace_back(t + Eigen::Vector3i::Constant(base));
}

ShapePart Box(double x_mm, double y_mm, double z_mm,
              const Eigen::Vector3d& at_mm = Eigen::Vector3d::Zero()) {
  ShapePart p;
  p.kind = PartKind::kBox;
  p.size_m = Eigen::Vector3d(x_mm, y_mm, z_mm) * 1e-3;
  p.X_OP.translation() = at_mm * 1e-3;
  return p;
}
ShapePart Cylinder(double diameter_mm, double length_mm,
                   const Eigen::Vector3d& at_mm = Eigen::Vector3d::Zero()) {
  ShapePart p;
  p.kind = PartKind::kCylinder;
  p.size_m = Eigen::Vector3d(diameter_mm, diameter_mm, length_mm) * 1e-3;
  p.X_OP.translation() = at_mm * 1e-3;
  return p;
}
ShapePart Sphere(double diameter_mm, const Eigen::Vector3d& at_mm = Eigen::Vector3d::Zero()) {
  ShapePart p;
  p.kind = PartKind::kSphere;
  p.size_m = Eigen::Vector3d::Constant(diameter_mm * 1e-3);
  p.X_OP.translation() = at_mm * 1e-3;
  return p;
}
// A convex hull of an ellipsoid with these full axes, sampled on a latitude/longitude grid.
ShapePart Ellipsoid(double x_mm, double y_mm, double z_mm) {
  ShapePart p;
  p.kind = PartKind::kConvexHull;
  const int rings = 8, sides = 16;
  p.points_m.emplace_back(0.0, 0.0, -z_mm * 0.5e-3);
  p.points_m.emplace_back(0.0, 0.0, z_mm * 0.5e-3);
  for (int k = 1; k < rings; ++k) {
    const double polar = kPi * k / rings;
    for (int i = 0; i < sides; ++i) {
      const double a = 2.0 * kPi * i / sides;
      p.points_m.emplace_back(x_mm * 0.5e-3 * std::sin(polar) * std::cos(a),
                              y_mm * 0.5e-3 * std::sin(polar) * std::sin(a),
                              -z_mm * 0.5e-3 * std::cos(polar));
    }
  }
  return p;
}

ObjectType Make(const std::string& name, const std::string& description,
                std::vector<ShapePart> parts, double mass_g, double friction,
                double restitution = 0.1) {
  ObjectType t;
  t.name = name;
  t.description = description;
  t.parts = std::move(parts);
  t.mass_kg = mass_g * 1e-3;
  t.friction = friction;
  t.restitution = restitution;
  return t;
}

// Dimensions [mm] and masses [g]: Calli et al. 2015, "The YCB object and model set", Table 1.
// Friction: cardboard 0.6, metal cans 0.4, plastic fruit 0.5, wood 0.6, rubber 0.8, foam 0.9.
std::vector<ObjectType> BuildCatalogue() {
  using V = Eigen::Vector3d;
  std::vector<ObjectType> c;
  c.push_back(Make("chips_can", "YCB 001 chips can, 75 x 250 mm", {Cylinder(75, 250)}, 205, 0.4));
  c.push_back(Make("master_chef_can", "YCB 002 master chef can, 102 x 139 mm",
                   {Cylinder(102, 139)}, 414, 0.4));
  c.push_back(Make("cracker_box", "YCB 003 cracker box, 60 x 158 x 210 mm", {Box(60, 158, 210)},
                   411, 0.6));
  c.push_back(
      Make("sugar_box", "YCB 004 sugar box, 38 x 89 x 175 mm", {Box(38, 89, 175)}, 514, 0.6));
  c.push_back(Make("tomato_soup_can", "YCB 005 tomato soup can, 66 x 101 mm", {Cylinder(66, 101)},
                   349, 0.4));
  // Body box plus a cap: 50 x 85 x 175 mm overall.
  c.push_back(Make("mustard_bottle", "YCB 006 mustard bottle, 50 x 85 x 175 mm (body + cap)",
                   {Box(50, 85, 150, V(0, 0, -12.5)), Cylinder(30, 25, V(0, 0, 75))}, 603, 0.5));
  c.push_back(Make("tuna_fish_can", "YCB 007 tuna fish can, 85 x 33 mm", {Cylinder(85, 33)}, 171,
                   0.4));
  c.push_back(Make("pudding_box", "YCB 008 pudding box, 35 x 110 x 89 mm", {Box(35, 110, 89)},
                   187, 0.6));
  c.push_back(Make("gelatin_box", "YCB 009 gelatin box, 28 x 85 x 73 mm", {Box(28, 85, 73)}, 97,
                   0.6));
  c.push_back(Make("potted_meat_can", "YCB 010 potted meat can, 50 x 97 x 82 mm",
                   {Box(50, 97, 82)}, 370, 0.4));
  // The banana's bend is not convex: its hull is a prolate ellipsoid of the same length.
  c.push_back(Make("banana", "YCB 011 banana, 36 x 190 mm (ellipsoid hull)",
                   {Ellipsoid(190, 36, 36)}, 66, 0.5));
  c.push_back(Make("apple", "YCB 013 apple, 75 mm", {Sphere(75)}, 68, 0.5));
  c.push_back(Make("lemon", "YCB 014 lemon, 54 x 68 mm (ellipsoid hull)", {Ellipsoid(68, 54, 54)},
                   29, 0.5));
  c.push_back(Make("peach", "YCB 015 peach, 59 mm", {Sphere(59)}, 33, 0.5));
  // Two overlapping spheres: 66 mm body, 44 mm neck, 100 mm tall.
  c.push_back(Make("pear", "YCB 016 pear, 66 x 100 mm (two spheres)",
                   {Sphere(66, V(0, 0, -17)), Sphere(44, V(0, 0, 28))}, 49, 0.5));
  c.push_back(Make("orange", "YCB 017 orange, 73 mm", {Sphere(73)}, 47, 0.5));
  c.push_back(Make("plum", "YCB 018 plum, 52 mm", {Sphere(52)}, 25, 0.5));
  c.push_back(Make("bleach_cleanser", "YCB 021 bleach cleanser, 65 x 98 x 250 mm",
                   {Box(65, 98, 250)}, 1131, 0.5));
  // Handle ignored: a solid cylinder of the mug's outer size.
  c.push_back(Make("mug", "YCB 025 mug, 80 x 82 mm (solid, no handle)", {Cylinder(80, 82)}, 118,
                   0.5));
  c.push_back(
      Make("wood_block", "YCB 036 wood block, 85 x 85 x 200 mm", {Box(85, 85, 200)}, 729, 0.6));
  c.push_back(Make("large_marker", "YCB 040 large marker, 18 x 121 mm", {Cylinder(18, 121)}, 15.8,
                   0.5));
  // Handle 31 x 90 mm and shaft 6 x 125 mm along z: 215 mm overall.
  c.push_back(Make("flat_screwdriver", "YCB 044 flat screwdriver, 31 x 215 mm (handle + shaft)",
                   {Cylinder(31, 90, V(0, 0, -62.5)), Cylinder(6, 125, V(0, 0, 45))}, 98.4, 0.5));
  c.push_back(Make("softball", "YCB 054 softball, 96 mm", {Sphere(96)}, 191, 0.8, 0.2));
  c.push_back(Make("baseball", "YCB 055 baseball, 75 mm", {Sphere(75)}, 148, 0.7, 0.2));
  c.push_back(Make("tennis_ball", "YCB 056 tennis ball, 64.7 mm", {Sphere(64.7)}, 58, 0.8, 0.2));
  c.push_back(Make("racquetball", "YCB 057 racquetball, 55.3 mm", {Sphere(55.3)}, 41, 0.8, 0.2));
  c.push_back(Make("golf_ball", "YCB 058 golf ball, 42.7 mm", {Sphere(42.7)}, 46, 0.6, 0.2));
  c.push_back(
      Make("foam_brick", "YCB 061 foam brick, 50 x 75 x 50 mm", {Box(50, 75, 50)}, 28, 0.9));
  // Stacking cups are hollow; a solid cylinder of cup 065-a's outer size.
  c.push_back(Make("cup", "YCB 065-a cup, 55 x 60 mm (solid)", {Cylinder(55, 60)}, 13, 0.5));
  c.push_back(Make("colored_wood_block", "YCB 070 coloured wood block, 26 mm cube",
                   {Box(26, 26, 26)}, 10.8, 0.6));
  c.push_back(
      Make("rubiks_cube", "YCB 077 Rubik's cube, 57 mm cube", {Box(57, 57, 57)}, 252, 0.6));
  c.push_back(
      Make("sponge", "YCB 026 sponge, 72 x 114 x 14 mm", {Box(72, 114, 14)}, 6.2, 0.9));
  for (const auto& t : c) t.Validate();
  return c;
}

}  // namespace

const char* ToString(PartKind kind) {
  switch (kind) {
    case PartKind::kBox: return "box";
    case PartKind::kCylinder: return "cylinder";
    case PartKind::kSphere: return "sphere";
    case PartKind::kConvexHull: return "convex_hull";
  }
  return "unknown";
}

double ShapePart::Volume() const {
  switch (kind) {
    case PartKind::kBox: return size_m.x() * size_m.y() * size_m.z();
    case PartKind::kCylinder: return kPi * size_m.x() * size_m.x() / 4.0 * size_m.z();
    case PartKind::kSphere: return kPi * size_m.x() * size_m.x() * size_m.x() / 6.0;
    case PartKind::kConvexHull: return SignedVolume(ConvexHull(points_m));
  }
  return 0.0;
}

void ObjectType::Validate() const {
  const std::string where = "object type '" + name + "'";
  if (name.empty()) Bad("object type", "name", "is empty");
  if (parts.empty()) Bad(where, "parts", "is empty (an object needs at least one part)");
  CheckRange(where, "mass_kg", mass_kg, 0.0, 1000.0, true);
  CheckRange(where, "friction", friction, 0.0, 10.0);
  CheckRange(where, "rolling_friction", rolling_friction, 0.0, 1.0);
  CheckRange(where, "restitution", restitution, 0.0, 1.0);
  for (size_t i = 0; i < parts.size(); ++i) {
    const ShapePart& p = parts[i];
    const std::string field = "parts[" + std::to_string(i) + "]";
    if (!p.X_OP.matrix().allFinite()) Bad(where, field + ".X_OP", "is not finite");
    const Eigen::Matrix3d R = p.X_OP.linear();
    if (!(R.transpose() * R).isApprox(Eigen::Matrix3d::Identity(), 1e-6) || R.determinant() < 0) {
      Bad(where, field + ".X_OP", "is not a rigid transform");
    }
    if (p.kind == PartKind::kConvexHull) {
      if (p.points_m.size() < 4) {
        Bad(where, field + ".points_m",
            "has " + std::to_string(p.points_m.size()) + " points (a hull needs at least 4)");
      }
      for (const auto& q : p.points_m) {
        if (!q.allFinite()) Bad(where, field + ".points_m", "has a non-finite point");
        if (q.cwiseAbs().maxCoeff() > 10.0) {
          Bad(where, field + ".points_m", "has a point " + Num(q.norm()) + " m away (max 10 m)");
        }
      }
      double vol = 0.0;
      try {
        vol = p.Volume();
      } catch (const std::invalid_argument& e) {
        Bad(where, field + ".points_m", std::string("has no convex hull: ") + e.what());
      }
      if (!(vol > 1e-9)) {
        Bad(where, field + ".points_m", "spans a volume of " + Num(vol) + " m^3 (flat; min 1e-9)");
      }
      continue;
    }
    const int used = p.kind == PartKind::kBox ? 3 : (p.kind == PartKind::kCylinder ? 3 : 1);
    for (int k = 0; k < used; ++k) {
      CheckRange(where, field + ".size_m[" + std::to_string(k) + "]", p.size_m[k], 0.0, 10.0,
                 true);
    }
    if (p.kind == PartKind::kCylinder && p.size_m.x() != p.size_m.y()) {
      Bad(where, field + ".size_m",
          "must have equal x and y (the diameter): " + Num(p.size_m.x()) + " vs " +
              Num(p.size_m.y()));
    }
  }
}

Eigen::AlignedBox3d ObjectType::Bounds() const {
  Eigen::AlignedBox3d box;
  const TriangleMesh mesh = Triangulate(*this);
  for (const auto& v : mesh.vertices_m) box.extend(v);
  return box;
}

double ObjectType::BoundingRadius() const {
  double r = 0.0;
  const TriangleMesh mesh = Triangulate(*this);
  for (const auto& v : mesh.vertices_m) r = std::max(r, v.norm());
  return r;
}

TriangleMesh ConvexHull(const std::vector<Eigen::Vector3d>& points, double shrink_m) {
  if (points.size() < 4) {
    throw std::invalid_argument("convex hull: needs at least 4 points, got " +
                                std::to_string(points.size()));
  }
  if (!(shrink_m >= 0.0) || !std::isfinite(shrink_m)) {
    throw std::invalid_argument("convex hull: shrink_m = " + Num(shrink_m) + " must be >= 0");
  }
  std::vector<double> coords;
  coords.reserve(points.size() * 3);
  for (const auto& p : points) coords.insert(coords.end(), {p.x(), p.y(), p.z()});
  btConvexHullComputer hull;
  // Clamp the shrink to a quarter of the inner radius so a thin part keeps a volume.
  const double got = hull.compute(coords.data(), 3 * static_cast<int>(sizeof(double)),
                                  static_cast<int>(points.size()), shrink_m,
                                  shrink_m > 0 ? 0.25 : 0.0);
  if (got < 0 || hull.faces.size() < 4) {
    throw std::invalid_argument("convex hull: the " + std::to_string(points.size()) +
                                " points are degenerate (flat, collinear or coincident)");
  }
  TriangleMesh m;
  for (int i = 0; i < hull.vertices.size(); ++i) {
    const btVector3& v = hull.vertices[i];
    m.vertices_m.emplace_back(v.x(), v.y(), v.z());
  }
  // The computer works on a quantised grid (vertices come back a few micrometres off); without a
  // shrink every hull vertex is an input point, so snap back to the exact input.
  // The nearest input point (the first in input order on ties), searched outwards from the
  // vertex's x in the points sorted by x: a scan of millions of points stays fast.
  if (shrink_m == 0.0) {
    std::vector<size_t> by_x(points.size());
    for (size_t i = 0; i < by_x.size(); ++i) by_x[i] = i;
    std::stable_sort(by_x.begin(), by_x.end(),
                     [&](size_t a, size_t b) { return points[a].x() < points[b].x(); });
    for (auto& v : m.vertices_m) {
      const auto mid = std::lower_bound(by_x.begin(), by_x.end(), v.x(),
                                        [&](size_t i, double x) { return points[i].x() < x; });
      size_t best = points.size();
      double best_d = std::numeric_limits<double>::infinity();
      auto consider = [&](size_t i) {
        const double d = (points[i] - v).squaredNorm();
        if (d < best_d || (d == best_d && i < best)) {
          best_d = d;
          best = i;
        }
      };
      for (auto it = mid; it != by_x.end(); ++it) {
        const double dx = points[*it].x() - v.x();
        if (dx * dx > best_d) break;
        consider(*it);
      }
      for (auto it = mid; it != by_x.begin();) {
        --it;
        const double dx = points[*it].x() - v.x();
        if (dx * dx > best_d) break;
        consider(*it);
      }
      v = points[best];
    }
  }
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (const auto& v : m.vertices_m) centre += v;
  centre /= static_cast<double>(m.vertices_m.size());
  for (int f = 0; f < hull.faces.size(); ++f) {
    std::vector<int> ring;
    const btConvexHullComputer::Edge* start = &hull.edges[hull.faces[f]];
    const btConvexHullComputer::Edge* e = start;
    do {
      ring.push_back(e->getTargetVertex());
      e = e->getNextEdgeOfFace();
    } while (e != start && ring.size() <= static_cast<size_t>(hull.vertices.size()));
    for (size_t k = 1; k + 1 < ring.size(); ++k) {
      Eigen::Vector3i t(ring[0], ring[k], ring[k + 1]);
      const Eigen::Vector3d& a = m.vertices_m[t[0]];
      const Eigen::Vector3d n = (m.vertices_m[t[1]] - a).cross(m.vertices_m[t[2]] - a);
      if (n.dot(a - centre) < 0) std::swap(t[1], t[2]);
      m.triangles.push_back(t);
    }
  }
  if (!(SignedVolume(m) > 0.0)) {
    throw std::invalid_argument("convex hull: the points span no volume");
  }
  return m;
}

TriangleMesh TriangulatePart(const ShapePart& part, double max_error_m) {
  if (!(max_error_m > 0.0) || !std::isfinite(max_error_m)) {
    throw std::invalid_argument("triangulate: max_error_m = " + Num(max_error_m) +
                                " must be finite and > 0");
  }
  TriangleMesh local;
  switch (part.kind) {
    case PartKind::kBox: local = BoxMesh(part.size_m); break;
    case PartKind::kCylinder:
      local = CylinderMesh(part.size_m.x() / 2.0, part.size_m.z(), max_error_m);
      break;
    case PartKind::kSphere: local = SphereMesh(part.size_m.x() / 2.0, max_error_m); break;
    case PartKind::kConvexHull: local = ConvexHull(part.points_m); break;
  }
  TriangleMesh out;
  Append(out, local, part.X_OP);
  return out;
}

TriangleMesh Triangulate(const ObjectType& type, double max_error_m) {
  TriangleMesh out;
  for (const auto& part : type.parts) {
    Append(out, TriangulatePart(part, max_error_m), Eigen::Isometry3d::Identity());
  }
  return out;
}

const std::vector<ObjectType>& Catalogue() {
  static const std::vector<ObjectType> catalogue = BuildCatalogue();
  return catalogue;
}

const ObjectType& FindCatalogueType(const std::string& name, const std::string& field) {
  for (const auto& t : Catalogue()) {
    if (t.name == name) return t;
  }
  std::string names;
  for (const auto& t : Catalogue()) names += (names.empty() ? "" : ", ") + t.name;
  throw std::invalid_argument(field + ": unknown object type '" + name + "' (catalogue: " +
                              names + ")");
}

void CosmeticOptions::Validate() const {
  const std::string where = "cosmetic container";
  CheckRange(where, "cosmetic.diameter_m", diameter_m, 0.01, 0.2);
  CheckRange(where, "cosmetic.height_m", height_m, 0.02, 0.4);
  CheckRange(where, "cosmetic.cap_diameter_fraction", cap_diameter_fraction, 0.0, 1.0, true);
  CheckRange(where, "cosmetic.cap_height_fraction", cap_height_fraction, 0.0, 0.5, true);
  CheckRange(where, "cosmetic.mass_kg", mass_kg, 0.0, 5.0, true);
  CheckRange(where, "cosmetic.friction", friction, 0.0, 10.0);
}

ObjectType CosmeticContainer(const CosmeticOptions& o) {
  o.Validate();
  ObjectType t;
  t.name = "cosmetic";
  t.mass_kg = o.mass_kg;
  t.friction = o.friction;
  const double d_mm = o.diameter_m * 1e3, h_mm = o.height_m * 1e3;
  if (o.shape == CosmeticShape::kCylinder) {
    t.description = "cosmetic jar, " + Num(d_mm) + " x " + Num(h_mm) + " mm";
    t.parts = {Cylinder(d_mm, h_mm)};
  } else {
    const double cap_h = h_mm * o.cap_height_fraction, body_h = h_mm - cap_h;
    t.description = "cosmetic bottle, " + Num(d_mm) + " x " + Num(h_mm) + " mm";
    t.parts = {Cylinder(d_mm, body_h, Eigen::Vector3d(0, 0, -h_mm / 2 + body_h / 2)),
               Cylinder(d_mm * o.cap_diameter_fraction, cap_h,
                        Eigen::Vector3d(0, 0, h_mm / 2 - cap_h / 2))};
  }
  t.Validate();
  return t;
}

}  // namespace dbp::sim
