#include "dbp/sim/oracle.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <sstream>
#include <stdexcept>

#include <BulletCollision/CollisionDispatch/btCollisionWorld.h>
#include <BulletCollision/CollisionShapes/btBoxShape.h>
#include <BulletDynamics/Dynamics/btRigidBody.h>
#include <BulletDynamics/Featherstone/btMultiBodyDynamicsWorld.h>

#include "bullet_convert.h"
#include "dbp/sim/camera.h"
#include "dbp/sim/trial.h"

namespace dbp::sim {
namespace {

std::string Num(double v) {
  std::ostringstream s;
  s.precision(9);
  s << v;
  return s.str();
}

void CheckRange(const char* field, double v, double lo, double hi, bool open_lo = false) {
  if (!std::isfinite(v) || v > hi || (open_lo ? v <= lo : v < lo)) {
    throw std::invalid_argument(std::string("oracle.") + field + " must be in " +
                                (open_lo ? "(" : "[") + Num(lo) + ", " + Num(hi) + "], got " +
                                Num(v));
  }
}

using internal::Bt;

// A convex polygon of at most 3 + 4 vertices (a triangle clipped by four planes).
struct Polygon {
  std::array<Eigen::Vector3d, 8> p;
  int n = 0;
};

// Keeps the part of `in` with n.x <= k (Sutherland-Hodgman, one plane).
Polygon ClipHalfSpace(const Polygon& in, const Eigen::Vector3d& n, double k) {
  Polygon out;
  for (int i = 0; i < in.n; ++i) {
    const Eigen::Vector3d& a = in.p[i];
    const Eigen::Vector3d& b = in.p[(i + 1) % in.n];
    const double da = n.dot(a) - k, db = n.dot(b) - k;
    if (da <= 0.0) out.p[out.n++] = a;
    if ((da < 0.0 && db > 0.0) || (da > 0.0 && db < 0.0)) {
      out.p[out.n++] = a + (b - a) * (da / (da - db));
    }
  }
  return out;
}

// The object's surface inside the pads' band: its extent along the closing direction d and, at
// each end, the surface normal best aligned with the pad pushing there.
struct BandExtent {
  bool hit = false;
  double lo = 0.0, hi = 0.0;              // along d
  double cos_lo = -1.0, cos_hi = -1.0;    // best cos(normal, -d) at lo and cos(normal, d) at hi
  double span_lo = 0.0, span_hi = 0.0;    // height of the surface within kTol of lo and of hi
};

BandExtent ExtentInBand(const std::vector<Eigen::Vector3d>& v,
                        const std::vector<Eigen::Vector3i>& tris,
                        const std::vector<Eigen::Vector3d>& normals, const Eigen::Vector3d& d,
                        const Eigen::Vector3d& e, double e0, double half_width, double z_lo,
                        double z_hi) {
  struct Piece {
    double lo, hi;
    int tri;
    Polygon poly;
  };
  std::vector<Piece> pieces;
  BandExtent out;
  const Eigen::Vector3d z(0, 0, 1);
  for (std::size_t t = 0; t < tris.size(); ++t) {
    Polygon poly;
    poly.n = 3;
    for (int k = 0; k < 3; ++k) poly.p[k] = v[tris[t][k]];
    // Quick rejection on the band and the height range.
    double emin = 1e30, emax = -1e30, zmin = 1e30, zmax = -1e30;
    for (int k = 0; k < 3; ++k) {
      const double ek = e.dot(poly.p[k]);
      emin = std::min(emin, ek);
      emax = std::max(emax, ek);
      zmin = std::min(zmin, poly.p[k].z());
      zmax = std::max(zmax, poly.p[k].z());
    }
    if (emin > e0 + half_width || emax < e0 - half_width || zmin > z_hi || zmax < z_lo) continue;
    poly = ClipHalfSpace(poly, e, e0 + half_width);
    if (poly.n) poly = ClipHalfSpace(poly, -e, -(e0 - half_width));
    if (poly.n) poly = ClipHalfSpace(poly, z, z_hi);
    if (poly.n) poly = ClipHalfSpace(poly, -z, -z_lo);
    if (poly.n == 0) continue;
    Piece piece{1e30, -1e30, static_cast<int>(t), poly};
    for (int k = 0; k < poly.n; ++k) {
      const double dk = d.dot(poly.p[k]);
      piece.lo = std::min(piece.lo, dk);
      piece.hi = std::max(piece.hi, dk);
    }
    pieces.push_back(piece);
    if (!out.hit) {
      out.lo = piece.lo;
      out.hi = piece.hi;
      out.hit = true;
    } else {
      out.lo = std::min(out.lo, piece.lo);
      out.hi = std::max(out.hi, piece.hi);
    }
  }
  if (!out.hit) return out;
  // The pads touch the surface where it is extreme along d (within a millimetre); of the faces
  // there, the best aligned one carries the contact.
  constexpr double kTol = 0.001;
  double s_lo[2] = {1e30, 1e30}, s_hi[2] = {-1e30, -1e30};
  auto grow = [&](int k, const Polygon& part) {
    for (int i = 0; i < part.n; ++i) {
      s_lo[k] = std::min(s_lo[k], part.p[i].z());
      s_hi[k] = std::max(s_hi[k], part.p[i].z());
    }
  };
  for (const Piece& p : pieces) {
    const Eigen::Vector3d& n = normals[p.tri];
    if (p.hi >= out.hi - kTol) {
      out.cos_hi = std::max(out.cos_hi, n.dot(d));
      grow(1, ClipHalfSpace(p.poly, -d, -(out.hi - kTol)));
    }
    if (p.lo <= out.lo + kTol) {
      out.cos_lo = std::max(out.cos_lo, -n.dot(d));
      grow(0, ClipHalfSpace(p.poly, d, out.lo + kTol));
    }
  }
  out.span_lo = std::max(0.0, s_hi[0] - s_lo[0]);
  out.span_hi = std::max(0.0, s_hi[1] - s_lo[1]);
  return out;
}

// The highest point of everything but a gripper: the trial's start reference.
double SceneTop(const btCollisionWorld& world) {
  double top = 0.0;
  const btCollisionObjectArray& all = world.getCollisionObjectArray();
  for (int i = 0; i < all.size(); ++i) {
    const btCollisionObject* obj = all[i];
    if (obj->getUserIndex() < 0) continue;
    btVector3 lo, hi;
    obj->getCollisionShape()->getAabb(obj->getWorldTransform(), lo, hi);
    if (std::isfinite(hi.z()) && hi.z() < 1e3) top = std::max(top, double(hi.z()));
  }
  return top;
}

// Sweeps: the first-hit fraction of a shape moved from `from` to `to` through the world (1 = no
// hit). Gripper parts (negative user index) are never in the world while planning.
double SweepFraction(const btCollisionWorld& world, const btConvexShape& shape,
                     const btTransform& from, const btTransform& to) {
  btCollisionWorld::ClosestConvexResultCallback cb(from.getOrigin(), to.getOrigin());
  cb.m_collisionFilterGroup = btBroadphaseProxy::AllFilter;
  cb.m_collisionFilterMask = btBroadphaseProxy::AllFilter;
  world.convexSweepTest(&shape, from, to, cb, 0.0);
  return cb.hasHit() ? cb.m_closestHitFraction : 1.0;
}

}  // namespace

// The scene as the camera sees it: the highest rendered surface point in each cell of a grid
// over the world's xy plane (the noise-free frame's depth, back-projected along each pixel's
// ray). Rendered points lie on the objects' tessellations, within a fraction of a millimetre of
// their collision shapes, and the sweeps' boxes are grown by OracleOptions::clearance_m (2 mm):
// a cell wholly inside a gripper box's footprint (the box as it is, not grown) whose top lies
// above the box's underside holds geometry that the grown box's sweep down to there meets. A
// candidate such a cell blocks is blocked without sweeping it; the others are swept as before,
// so every plan is the same.
struct OracleTopView {
  static constexpr double kCell = 0.002;  // [m], about 1.4 camera pixels at the bin floor
  Eigen::Vector2d origin = Eigen::Vector2d::Zero();
  int nx = 0, ny = 0;
  std::vector<float> top;  // -inf where no point fell

  // The grid covers the container and 10 cm around it; points outside it are left out (a
  // candidate there is swept).
  OracleTopView(const Frame& f, const ContainerSpec& container) {
    const Eigen::Vector2d half = 0.5 * container.inner_size_m.head<2>() +
                                 Eigen::Vector2d::Constant(container.wall_thickness_m + 0.1);
    origin = -half;
    nx = static_cast<int>(std::ceil(2.0 * half.x() / kCell));
    ny = static_cast<int>(std::ceil(2.0 * half.y() / kCell));
    top.assign(static_cast<std::size_t>(nx) * ny, -std::numeric_limits<float>::infinity());
    // A pixel's point is o + z (r0 + u du + v dv): its ray, scaled to unit z-depth, is linear in
    // the pixel's coordinates.
    const Intrinsics& k = f.intrinsics;
    const Eigen::Matrix3d& R = f.X_WC.linear();
    const Eigen::Vector3d o = f.X_WC.translation();
    const Eigen::Vector3d du = R.col(0) / k.fx, dv = R.col(1) / k.fy;
    const Eigen::Vector3d r0 = R.col(2) - k.cx * du - k.cy * dv;
    for (int v = 0; v < f.depth_m.rows; ++v) {
      const float* row = f.depth_m.ptr<float>(v);
      const Eigen::Vector3d rv = r0 + v * dv;
      for (int u = 0; u < f.depth_m.cols; ++u) {
        const double z = row[u];
        if (!(z > 0.0) || !std::isfinite(z)) continue;
        const Eigen::Vector3d p = o + z * (rv + u * du);
        const double x = (p.x() - origin.x()) / kCell, y = (p.y() - origin.y()) / kCell;
        if (!(x >= 0.0 && y >= 0.0 && x < nx && y < ny)) continue;
        float& t = top[static_cast<std::size_t>(y) * nx + static_cast<std::size_t>(x)];
        t = std::max(t, static_cast<float>(p.z()));
      }
    }
  }

  // Whether a cell wholly inside the footprint of a box with a vertical axis holds a point above
  // its underside (false for a box without one).
  bool Blocks(const PosedGripperBox& b) const {
    if (top.empty()) return false;
    const Eigen::Matrix3d& R = b.X_WB.linear();
    int up = -1;
    for (int a = 0; a < 3; ++a) {
      if (std::abs(R(2, a)) > 1.0 - 1e-9) up = a;
    }
    if (up < 0) return false;
    const int a1 = (up + 1) % 3, a2 = (up + 2) % 3;
    const Eigen::Vector2d u1 = R.col(a1).head<2>(), u2 = R.col(a2).head<2>();
    // The whole cell inside: its centre at least half a cell diagonal inside each side.
    const double inset = 0.5 * std::sqrt(2.0) * kCell;
    const double h1 = 0.5 * b.size_m[a1] - inset, h2 = 0.5 * b.size_m[a2] - inset;
    if (h1 <= 0.0 || h2 <= 0.0) return false;
    const Eigen::Vector2d c = b.X_WB.translation().head<2>();
    const float bottom = static_cast<float>(b.X_WB.translation().z() - 0.5 * b.size_m[up]);
    const double rx = std::abs(u1.x()) * h1 + std::abs(u2.x()) * h2;
    const double ry = std::abs(u1.y()) * h1 + std::abs(u2.y()) * h2;
    const int i0 = std::max(0, static_cast<int>(std::floor((c.x() - rx - origin.x()) / kCell)));
    const int i1 =
        std::min(nx - 1, static_cast<int>(std::floor((c.x() + rx - origin.x()) / kCell)));
    const int j0 = std::max(0, static_cast<int>(std::floor((c.y() - ry - origin.y()) / kCell)));
    const int j1 =
        std::min(ny - 1, static_cast<int>(std::floor((c.y() + ry - origin.y()) / kCell)));
    for (int j = j0; j <= j1; ++j) {
      const float* row = top.data() + static_cast<std::size_t>(j) * nx;
      const double cy = origin.y() + (j + 0.5) * kCell - c.y();
      for (int i = i0; i <= i1; ++i) {
        if (!(row[i] > bottom)) continue;
        const double cx = origin.x() + (i + 0.5) * kCell - c.x();
        if (std::abs(cx * u1.x() + cy * u1.y()) <= h1 &&
            std::abs(cx * u2.x() + cy * u2.y()) <= h2) {
          return true;
        }
      }
    }
    return false;
  }
};

void OracleOptions::Validate() const {
  CheckRange("angle_step_deg", angle_step_deg, 1.0, 10.0);
  CheckRange("offset_step_m", offset_step_m, 0.001, 0.05);
  if (offset_count < 0 || offset_count > 10) {
    throw std::invalid_argument("oracle.offset_count must be in [0, 10], got " +
                                std::to_string(offset_count));
  }
  CheckRange("opening_margin_m", opening_margin_m, 0.0, 0.05);
  CheckRange("min_opening_margin_m", min_opening_margin_m, 0.0, opening_margin_m);
  CheckRange("clearance_m", clearance_m, 0.0, 0.01);
  if (!(clearance_m < min_opening_margin_m) && min_opening_margin_m > 0.0) {
    throw std::invalid_argument("oracle.clearance_m must be below oracle.min_opening_margin_m (" +
                                Num(min_opening_margin_m) + "), got " + Num(clearance_m));
  }
  CheckRange("tip_clearance_m", tip_clearance_m, 0.0, 0.05);
  CheckRange("min_grip_depth_m", min_grip_depth_m, 0.001, 0.1);
  CheckRange("min_contact_height_m", min_contact_height_m, 0.0, 0.03);
  if (min_visible_px < 1 || min_visible_px > 10000) {
    throw std::invalid_argument("oracle.min_visible_px must be in [1, 10000], got " +
                                std::to_string(min_visible_px));
  }
  CheckRange("pad_friction", pad_friction, 0.0, 5.0, true);
  CheckRange("start_clearance_m", start_clearance_m, 0.001, 1.0);
  CheckRange("mesh_error_m", mesh_error_m, 1e-4, 0.005);
}

Oracle::Oracle(const Scene& scene, GripperModel gripper, const OracleOptions& options)
    : scene_(scene), gripper_(std::move(gripper)), options_(options) {
  options_.Validate();
  meshes_.reserve(scene_.objects.size());
  for (const ObjectType& type : scene_.objects) {
    const TriangleMesh m = Triangulate(type, options_.mesh_error_m);
    meshes_.push_back({m.vertices_m, m.triangles});
  }
}

Oracle::Posed Oracle::Pose(const World& world, int id) const {
  const Mesh& mesh = meshes_.at(id - 1);
  const Eigen::Isometry3d X_WO = world.ObjectPose(id);
  Posed o;
  o.triangles = &mesh.triangles;
  o.vertices.resize(mesh.vertices.size());
  for (std::size_t i = 0; i < o.vertices.size(); ++i) o.vertices[i] = X_WO * mesh.vertices[i];
  o.normals.resize(mesh.triangles.size());
  for (std::size_t t = 0; t < o.normals.size(); ++t) {
    const Eigen::Vector3i& tri = mesh.triangles[t];
    const std::vector<Eigen::Vector3d>& v = o.vertices;
    o.normals[t] = (v[tri[1]] - v[tri[0]]).cross(v[tri[2]] - v[tri[0]]).normalized();
  }
  o.top = -1e30;
  o.bottom = 1e30;
  for (const Eigen::Vector3d& p : o.vertices) {
    o.top = std::max(o.top, p.z());
    o.bottom = std::min(o.bottom, p.z());
  }
  o.com = X_WO.translation().head<2>();
  if (const btRigidBody* body = world.object_body(id)) {
    const btVector3 c = body->getCenterOfMassPosition();
    o.com = Eigen::Vector2d(c.x(), c.y());
  }
  return o;
}

double Oracle::PadWidth() const {
  double pad_width = 0.0;
  for (const GripperBox& b : gripper_.left.boxes) pad_width = std::max(pad_width, b.size_m.y());
  return pad_width;
}

double Oracle::ConeOf(int id) const {
  return std::atan(options_.pad_friction * scene_.objects.at(id - 1).friction);
}

OracleCandidate Oracle::AtReach(const World& world, const OracleCandidate& c, double tip_z) const {
  return AtReach(Pose(world, c.object_id), c, tip_z);
}

OracleCandidate Oracle::AtReach(const Posed& o, const OracleCandidate& c, double tip_z) const {
  const Eigen::Vector3d d(std::cos(c.yaw_rad), std::sin(c.yaw_rad), 0.0);
  const Eigen::Vector3d e(-std::sin(c.yaw_rad), std::cos(c.yaw_rad), 0.0);
  OracleCandidate at = c;
  at.normal_angle_rad = M_PI;
  at.contact_height_m = 0.0;
  at.antipodal = false;
  const double z_lo = std::max(o.bottom, tip_z);
  const double z_hi = std::min(o.top, tip_z + gripper_.FingerLengthBelowPalm());
  if (!(z_lo < z_hi)) return at;
  const double half_band = 0.5 * PadWidth() + options_.clearance_m;
  const BandExtent ext = ExtentInBand(o.vertices, *o.triangles, o.normals, d, e,
                                      e.head<2>().dot(c.centre_xy), half_band, z_lo, z_hi);
  if (!ext.hit) return at;
  at.normal_angle_rad = std::acos(std::clamp(std::min(ext.cos_lo, ext.cos_hi), -1.0, 1.0));
  at.contact_height_m = std::min(ext.span_lo, ext.span_hi);
  at.antipodal = c.antipodal && at.normal_angle_rad <= ConeOf(c.object_id) &&
                 at.contact_height_m >= options_.min_contact_height_m;
  at.extent_m = ext.hi - ext.lo;
  at.width_m = std::min(gripper_.MaxOpening(), at.extent_m + 2.0 * options_.opening_margin_m);
  const double mid = 0.5 * (ext.lo + ext.hi);
  at.centre_xy = c.centre_xy + (mid - d.head<2>().dot(c.centre_xy)) * d.head<2>();
  return at;
}

std::vector<OracleCandidate> Oracle::Candidates(const World& world, int id) const {
  return Candidates(Pose(world, id), id);
}

std::vector<OracleCandidate> Oracle::Candidates(const Posed& o, int id) const {
  const std::vector<Eigen::Vector3d>& v = o.vertices;
  const std::vector<Eigen::Vector3d>& normals = o.normals;
  const double top = o.top, bottom = o.bottom;
  const Eigen::Vector2d com = o.com;
  // The pads span the finger length below the palm; the palm cannot go below the object's top.
  const double z_lo = std::max(bottom, top - gripper_.FingerLengthBelowPalm());
  const double pad_width = PadWidth();
  const double half_band = 0.5 * pad_width + options_.clearance_m;
  const double stroke = gripper_.MaxOpening();
  const double mu = options_.pad_friction * scene_.objects[id - 1].friction;
  const double cone_cos = std::cos(std::atan(mu));

  std::vector<OracleCandidate> out;
  const int directions = static_cast<int>(std::ceil(180.0 / options_.angle_step_deg - 1e-9));
  for (int k = 0; k < directions; ++k) {
    const double yaw = k * options_.angle_step_deg * M_PI / 180.0;
    const Eigen::Vector3d d(std::cos(yaw), std::sin(yaw), 0.0);
    const Eigen::Vector3d e(-std::sin(yaw), std::cos(yaw), 0.0);
    for (int j = -options_.offset_count; j <= options_.offset_count; ++j) {
      const Eigen::Vector2d line = com + j * options_.offset_step_m * e.head<2>();
      const double e0 = e.head<2>().dot(line);
      const BandExtent ext = ExtentInBand(v, *o.triangles, normals, d, e, e0, half_band, z_lo, top);
      if (!ext.hit) continue;
      OracleCandidate c;
      c.object_id = id;
      c.yaw_rad = yaw;
      c.extent_m = ext.hi - ext.lo;
      c.width_m = std::min(stroke, c.extent_m + 2.0 * options_.opening_margin_m);
      const double mid = 0.5 * (ext.lo + ext.hi);
      c.centre_xy = line + (mid - d.head<2>().dot(line)) * d.head<2>();
      const double worst_cos = std::min(ext.cos_lo, ext.cos_hi);
      c.normal_angle_rad = std::acos(std::clamp(worst_cos, -1.0, 1.0));
      c.contact_height_m = std::min(ext.span_lo, ext.span_hi);
      c.antipodal = worst_cos >= cone_cos && c.contact_height_m >= options_.min_contact_height_m;
      c.com_offset_m = (c.centre_xy - com).norm();
      out.push_back(c);
    }
  }
  // Antipodal first; then the smallest sum of three normalised costs: the contact normals'
  // deviation (in friction cones), the centre's distance from the centre of mass (in pad widths:
  // torque about the closing line) and the opening (in strokes: the narrowest cross-section, e.g.
  // across a bottle rather than along it).
  const double cone = std::atan(mu);
  for (OracleCandidate& c : out) {
    c.cost = c.normal_angle_rad / cone + c.com_offset_m / pad_width + c.extent_m / stroke;
  }
  std::stable_sort(out.begin(), out.end(), [](const OracleCandidate& a, const OracleCandidate& b) {
    if (a.antipodal != b.antipodal) return a.antipodal;
    return a.cost < b.cost;
  });
  return out;
}

std::vector<Oracle::Visible> Oracle::VisibleObjects(const World& world, const Frame& frame) const {
  // Visible objects (noise-free id image), highest first.
  std::map<int, int> pixels;
  for (int r = 0; r < frame.ids.rows; ++r) {
    const uint16_t* row = frame.ids.ptr<uint16_t>(r);
    for (int c = 0; c < frame.ids.cols; ++c) {
      if (row[c] > 0) ++pixels[row[c]];
    }
  }
  std::vector<Visible> visible;
  for (const auto& [id, n] : pixels) {
    if (n < options_.min_visible_px || !world.IsPresent(id)) continue;
    const Mesh& mesh = meshes_.at(id - 1);
    const Eigen::Isometry3d X_WO = world.ObjectPose(id);
    double top = -1e30, bottom = 1e30;
    for (const Eigen::Vector3d& p : mesh.vertices) {
      const double z = (X_WO * p).z();
      top = std::max(top, z);
      bottom = std::min(bottom, z);
    }
    visible.push_back({id, top, bottom});
  }
  std::stable_sort(visible.begin(), visible.end(),
                   [](const Visible& a, const Visible& b) { return a.top > b.top; });
  return visible;
}

Oracle::Descent Oracle::MakeDescent(const World& world, const Frame& frame) const {
  Descent d;
  if (options_.top_view) d.view = std::make_shared<const OracleTopView>(frame, scene_.container);
  d.start_z = SceneTop(world.dynamics_world()) + options_.start_clearance_m +
              gripper_.FingerTipOffsetFromTcp();
  d.z_min = options_.tip_clearance_m + options_.clearance_m;
  // The sweep shapes: every gripper box grown by the clearance.
  for (const PosedGripperBox& b :
       GripperBoxesAt(gripper_, TopDownPose(Eigen::Vector3d::Zero(), 0.0), gripper_.MaxOpening())) {
    auto box = std::make_unique<btBoxShape>(
        Bt(Eigen::Vector3d(0.5 * b.size_m + Eigen::Vector3d::Constant(options_.clearance_m))));
    box->setMargin(0.001);
    d.shapes.push_back(std::move(box));
  }
  return d;
}

double Oracle::ReachOf(const World& world, const Descent& d, const OracleCandidate& c,
                       double limit) const {
  const btCollisionWorld& cw = world.dynamics_world();
  const Eigen::Vector3d top_p(c.centre_xy.x(), c.centre_xy.y(), d.start_z);
  const std::vector<PosedGripperBox> from =
      GripperBoxesAt(gripper_, TopDownPose(top_p, c.yaw_rad), c.width_m);
  // Where the top view shows the way down to the limit blocked, the sweep would find it so.
  if (d.view) {
    const Eigen::Vector3d at_limit(c.centre_xy.x(), c.centre_xy.y(), limit);
    for (const PosedGripperBox& b :
         GripperBoxesAt(gripper_, TopDownPose(at_limit, c.yaw_rad), c.width_m)) {
      if (d.view->Blocks(b)) return std::numeric_limits<double>::infinity();
    }
  }
  // The palm's boxes come first (GripperBoxesAt): the part most often blocked, so most
  // candidates need one sweep.
  double reach = d.z_min;
  for (std::size_t b = 0; b < from.size() && reach <= limit; ++b) {
    Eigen::Isometry3d to = from[b].X_WB;
    to.translation().z() -= d.start_z - d.z_min;
    const double f = SweepFraction(cw, *d.shapes[b], Bt(from[b].X_WB), Bt(to));
    reach = std::max(reach, d.start_z - f * (d.start_z - d.z_min));
  }
  return reach;
}

OracleCandidate Oracle::Judged(const OracleCandidate& placed, const OracleCandidate& at) {
  OracleCandidate c = placed;
  c.normal_angle_rad = at.normal_angle_rad;
  c.contact_height_m = at.contact_height_m;
  c.antipodal = at.antipodal;
  return c;
}

Grasp Oracle::ToGrasp(const OracleCandidate& c, double reach_z, double score) const {
  const Intrinsics& k = scene_.camera.intrinsics;
  const Eigen::Isometry3d X_CW = scene_.camera.X_WC.inverse();
  Grasp g;
  g.cluster_id = c.object_id;
  g.p_CG = X_CW * Eigen::Vector3d(c.centre_xy.x(), c.centre_xy.y(), reach_z);
  const Eigen::Vector3d x_C =
      X_CW.linear() * Eigen::Vector3d(std::cos(c.yaw_rad), std::sin(c.yaw_rad), 0.0);
  const Eigen::Vector3d z_C = X_CW.linear() * Eigen::Vector3d(0.0, 0.0, -1.0);
  g.R_CG.col(0) = x_C;
  g.R_CG.col(1) = z_C.cross(x_C);
  g.R_CG.col(2) = z_C;
  g.center_px = cv::Point2d(k.fx * g.p_CG.x() / g.p_CG.z() + k.cx,
                            k.fy * g.p_CG.y() / g.p_CG.z() + k.cy);
  double angle = std::atan2(x_C.y(), x_C.x()) * 180.0 / M_PI;
  angle = std::fmod(angle + 360.0, 180.0);
  g.angle_deg = angle >= 180.0 ? 0.0 : angle;
  g.width_m = c.width_m;
  g.width_px = k.fx * c.width_m / g.p_CG.z();
  g.reach_depth_m = g.p_CG.z();
  g.score = score;
  return g;
}

PlanResult Oracle::Plan(World& world, const PlanInput& input) {
  ValidateAvoidPlaces(input.avoid);
  counts_ = OracleCounts();
  PlanResult result;
  const Eigen::Isometry3d X_CW = scene_.camera.X_WC.inverse();
  const Frame frame = world.Render();
  const std::vector<Visible> visible = VisibleObjects(world, frame);
  counts_.objects_visible = static_cast<int>(visible.size());
  const Descent descent = MakeDescent(world, frame);

  struct Found {
    OracleCandidate c;
    double reach_z;
  };
  std::optional<Found> fallback;
  std::optional<Found> chosen;
  for (const Visible& obj : visible) {
    const double required =
        std::min(options_.min_grip_depth_m, 0.6 * (obj.top - obj.bottom));
    const Posed posed = Pose(world, obj.id);
    const std::vector<OracleCandidate> candidates = Candidates(posed, obj.id);
    counts_.candidates += static_cast<int>(candidates.size());
    for (const OracleCandidate& c : candidates) {
      if (c.extent_m + 2.0 * options_.min_opening_margin_m > gripper_.MaxOpening()) {
        ++counts_.too_wide;
        continue;
      }
      ++counts_.swept;
      const double limit = obj.top - required;
      const double reach = ReachOf(world, descent, c, limit);
      if (reach > limit) {
        ++counts_.blocked;
        if (std::isinf(reach)) ++counts_.blocked_in_view;
        continue;
      }
      const Eigen::Vector3d p_CG = X_CW * Eigen::Vector3d(c.centre_xy.x(), c.centre_xy.y(), reach);
      if (InAvoidPlace(input.avoid, p_CG)) {
        ++counts_.avoided;
        continue;
      }
      // The pads meet the object only between the reached finger tips and the object's top: a
      // round object gripped above its widest part meets them on a surface that faces up, and is
      // squeezed down and out; a pad that meets only a rim is levered off it.
      const OracleCandidate at = AtReach(posed, c, reach);
      if (at.antipodal) {
        chosen = Found{Judged(c, at), reach};
        // Centred between the surfaces the pads meet there, both pads touch together instead of
        // one pushing the object until the other arrives. The centred descent is swept again and
        // kept if it too reaches the grip depth and stays antipodal.
        // (Within 0.1 mm of the candidate it is the candidate.)
        const bool moved =
            (at.centre_xy - c.centre_xy).norm() > 1e-4 || std::abs(at.width_m - c.width_m) > 1e-4;
        const double centred_reach = moved ? ReachOf(world, descent, at, limit) : limit + 1.0;
        if (centred_reach <= limit &&
            !InAvoidPlace(input.avoid, X_CW * Eigen::Vector3d(at.centre_xy.x(), at.centre_xy.y(),
                                                              centred_reach))) {
          const OracleCandidate again = AtReach(posed, at, centred_reach);
          if (again.antipodal) chosen = Found{Judged(at, again), centred_reach};
        }
        break;
      }
      if (c.antipodal) ++counts_.shallow;
      // Without an antipodal grasp anywhere, the one closest to it at its reach.
      if (!fallback || at.normal_angle_rad < fallback->c.normal_angle_rad) {
        fallback = Found{Judged(c, at), reach};
      }
      if (!c.antipodal) break;  // the object's first collision-free non-antipodal candidate
    }
    if (chosen) break;
  }
  if (!chosen) chosen = fallback;
  if (!chosen) {
    std::ostringstream os;
    os << "no collision-free grasp on the " << counts_.objects_visible << " visible objects ("
       << counts_.candidates << " candidates: " << counts_.too_wide << " too wide, "
       << counts_.blocked << " blocked on the descent, " << counts_.avoided
       << " in places to avoid)";
    result.status = PlanStatus::kNoGrasp;
    result.message = os.str();
    return result;
  }
  // The score says how the pads meet the object: the normals' deviation in friction cones, below
  // 1 for an antipodal grasp and 1 more for a best-effort one.
  const OracleCandidate& c = chosen->c;
  const double score = c.normal_angle_rad / ConeOf(c.object_id) + (c.antipodal ? 0.0 : 1.0);
  result.grasps.push_back(ToGrasp(c, chosen->reach_z, score));
  if (!c.antipodal) ++counts_.best_effort;
  result.status = PlanStatus::kOk;
  return result;
}

std::vector<Grasp> Oracle::AntipodalGrasps(World& world, int max_per_object) {
  if (max_per_object < 1) {
    throw std::invalid_argument("AntipodalGrasps: max_per_object must be >= 1, got " +
                                std::to_string(max_per_object));
  }
  std::vector<Grasp> out;
  const Frame frame = world.Render();
  const Descent descent = MakeDescent(world, frame);
  for (const Visible& obj : VisibleObjects(world, frame)) {
    const double required = std::min(options_.min_grip_depth_m, 0.6 * (obj.top - obj.bottom));
    const double limit = obj.top - required;
    const Posed posed = Pose(world, obj.id);
    int taken = 0;
    // Candidates come antipodal first (Candidates' order): the first non-antipodal one ends them.
    for (const OracleCandidate& c : Candidates(posed, obj.id)) {
      if (!c.antipodal || taken >= max_per_object) break;
      if (c.extent_m + 2.0 * options_.min_opening_margin_m > gripper_.MaxOpening()) continue;
      const double reach = ReachOf(world, descent, c, limit);
      if (reach > limit) continue;
      const OracleCandidate at = AtReach(posed, c, reach);
      if (!at.antipodal) continue;
      out.push_back(ToGrasp(Judged(c, at), reach, c.cost));
      ++taken;
    }
  }
  return out;
}

OracleOptions OracleOptionsFor(const TrialOptions& trial) {
  OracleOptions o;
  o.pad_friction = trial.gripper.finger_friction;
  o.start_clearance_m = trial.start_clearance_m;
  return o;
}

std::function<PlanResult(const PlanInput&, const PlannerOptions&)> OraclePlanFunction(
    World& world, const GripperModel& gripper, const OracleOptions& options) {
  auto oracle = std::make_shared<Oracle>(world.scene(), gripper, options);
  World* w = &world;
  return [oracle, w](const PlanInput& input, const PlannerOptions&) {
    return oracle->Plan(*w, input);
  };
}

}  // namespace dbp::sim
