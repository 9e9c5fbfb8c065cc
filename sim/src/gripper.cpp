#include "dbp/sim/gripper.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>

#include <BulletCollision/BroadphaseCollision/btDispatcher.h>
#include <BulletCollision/CollisionShapes/btBoxShape.h>
#include <BulletCollision/NarrowPhaseCollision/btPersistentManifold.h>
#include <BulletCollision/CollisionShapes/btCompoundShape.h>
#include <BulletDynamics/Featherstone/btMultiBody.h>
#include <BulletDynamics/Featherstone/btMultiBodyDynamicsWorld.h>
#include <BulletDynamics/Featherstone/btMultiBodyGearConstraint.h>
#include <BulletDynamics/Featherstone/btMultiBodyJointLimitConstraint.h>
#include <BulletDynamics/Featherstone/btMultiBodyJointMotor.h>
#include <BulletDynamics/Featherstone/btMultiBodyLinkCollider.h>
#include <LinearMath/btTransformUtil.h>
#include <urdf_parser/urdf_parser.h>

#include "bullet_convert.h"

namespace dbp::sim {
namespace {

using internal::Bt;
using internal::Eig;

constexpr double kAxisTolerance = 1e-4;  // |cos| tolerance for "parallel" and "perpendicular"

std::string Num(double v) {
  std::ostringstream s;
  s.precision(9);
  s << v;
  return s.str();
}

[[noreturn]] void Fail(const std::string& source, const std::string& what) {
  throw std::invalid_argument(source + ": " + what);
}

Eigen::Isometry3d ToIsometry(const urdf::Pose& pose) {
  Eigen::Isometry3d x = Eigen::Isometry3d::Identity();
  x.translation() = Eigen::Vector3d(pose.position.x, pose.position.y, pose.position.z);
  Eigen::Quaterniond q(pose.rotation.w, pose.rotation.x, pose.rotation.y, pose.rotation.z);
  x.linear() = q.normalized().toRotationMatrix();
  return x;
}

bool IsIdentityRotation(const urdf::Rotation& r) {
  return std::abs(std::abs(r.w) - 1.0) < 1e-9 && std::abs(r.x) < 1e-9 && std::abs(r.y) < 1e-9 &&
         std::abs(r.z) < 1e-9;
}

GripperLink ConvertLink(const urdf::Link& link, const std::string& source) {
  GripperLink out;
  out.name = link.name;
  const std::string where = "link '" + link.name + "'";
  if (!link.inertial) Fail(source, where + " has no <inertial>: a gripper link needs a mass");
  const urdf::Inertial& in = *link.inertial;
  if (!(in.mass > 0.0) || !std::isfinite(in.mass)) {
    Fail(source, where + " inertial mass must be > 0, got " + Num(in.mass));
  }
  if (!IsIdentityRotation(in.origin.rotation)) {
    Fail(source, where + " inertial origin rpy must be 0 (principal axes along the link frame)");
  }
  if (in.ixy != 0.0 || in.ixz != 0.0 || in.iyz != 0.0) {
    Fail(source, where + " inertia products ixy, ixz, iyz must be 0, got " + Num(in.ixy) + ", " +
                     Num(in.ixz) + ", " + Num(in.iyz));
  }
  for (const auto& [name, value] : {std::pair{"ixx", in.ixx}, {"iyy", in.iyy}, {"izz", in.izz}}) {
    if (!(value > 0.0) || !std::isfinite(value)) {
      Fail(source, where + " inertia " + name + " must be > 0, got " + Num(value));
    }
  }
  out.mass_kg = in.mass;
  out.p_LCom = Eigen::Vector3d(in.origin.position.x, in.origin.position.y, in.origin.position.z);
  out.inertia_kgm2 = Eigen::Vector3d(in.ixx, in.iyy, in.izz);

  std::vector<urdf::CollisionSharedPtr> collisions = link.collision_array;
  if (collisions.empty() && link.collision) collisions.push_back(link.collision);
  if (collisions.empty()) Fail(source, where + " has no <collision>: the gripper needs its geometry");
  for (size_t i = 0; i < collisions.size(); ++i) {
    const urdf::Collision& c = *collisions[i];
    const std::string cwhere = where + " collision " + std::to_string(i);
    if (!c.geometry || c.geometry->type != urdf::Geometry::BOX) {
      Fail(source, cwhere + " must be a <box> (only boxes are supported for the gripper)");
    }
    const auto& box = static_cast<const urdf::Box&>(*c.geometry);
    GripperBox b;
    b.size_m = Eigen::Vector3d(box.dim.x, box.dim.y, box.dim.z);
    for (int k = 0; k < 3; ++k) {
      if (!(b.size_m[k] > 0.0) || !std::isfinite(b.size_m[k])) {
        Fail(source, cwhere + " box size must be > 0 on every side, got " + Num(b.size_m[0]) + " " +
                         Num(b.size_m[1]) + " " + Num(b.size_m[2]));
      }
    }
    b.X_LB = ToIsometry(c.origin);
    out.boxes.push_back(b);
  }
  return out;
}

FingerJoint ConvertJoint(const urdf::Joint& joint, const std::string& source) {
  FingerJoint out;
  out.name = joint.name;
  const std::string where = "joint '" + joint.name + "'";
  out.X_PJ = ToIsometry(joint.parent_to_joint_origin_transform);
  const Eigen::Vector3d axis(joint.axis.x, joint.axis.y, joint.axis.z);
  if (!(axis.norm() > 1e-12)) Fail(source, where + " axis must be non-zero");
  out.axis_J = axis.normalized();
  if (!joint.limits) Fail(source, where + " has no <limit>");
  const urdf::JointLimits& l = *joint.limits;
  if (!std::isfinite(l.lower) || !std::isfinite(l.upper) || !(l.upper > l.lower)) {
    Fail(source, where + " limit must have lower < upper, got lower=" + Num(l.lower) +
                     " upper=" + Num(l.upper));
  }
  if (!(l.effort > 0.0) || !std::isfinite(l.effort)) {
    Fail(source, where + " limit effort must be > 0 [N], got " + Num(l.effort));
  }
  if (!(l.velocity > 0.0) || !std::isfinite(l.velocity)) {
    Fail(source, where + " limit velocity must be > 0 [m/s], got " + Num(l.velocity));
  }
  out.lower_m = l.lower;
  out.upper_m = l.upper;
  out.effort_n = l.effort;
  out.velocity_mps = l.velocity;
  return out;
}

// Extent of a link's boxes along `dir` (palm frame), with the link at pose X_PL.
std::pair<double, double> Extent(const GripperLink& link, const Eigen::Isometry3d& X_PL,
                                 const Eigen::Vector3d& origin_P, const Eigen::Vector3d& dir_P) {
  double lo = std::numeric_limits<double>::infinity();
  double hi = -lo;
  for (const GripperBox& b : link.boxes) {
    const Eigen::Isometry3d X_PB = X_PL * b.X_LB;
    for (int c = 0; c < 8; ++c) {
      const Eigen::Vector3d corner((c & 1 ? 0.5 : -0.5) * b.size_m.x(),
                                   (c & 2 ? 0.5 : -0.5) * b.size_m.y(),
                                   (c & 4 ? 0.5 : -0.5) * b.size_m.z());
      const double t = dir_P.dot(X_PB * corner - origin_P);
      lo = std::min(lo, t);
      hi = std::max(hi, t);
    }
  }
  return {lo, hi};
}

Eigen::Isometry3d LinkPose(const FingerJoint& joint, double q) {
  return joint.X_PJ * Eigen::Translation3d(q * joint.axis_J);
}

// Inner gap between the pads along x_T for given joint positions.
double Gap(const GripperModel& m, double q_left, double q_right) {
  const Eigen::Vector3d o = m.X_PT.translation();
  const Eigen::Vector3d x = m.X_PT.linear().col(0);
  const auto left = Extent(m.left, LinkPose(m.left_joint, q_left), o, x);
  const auto right = Extent(m.right, LinkPose(m.right_joint, q_right), o, x);
  return right.first - left.second;
}

}  // namespace

double GripperModel::OpeningAt(double q_left_m) const {
  return Gap(*this, q_left_m, mimic_multiplier * q_left_m);
}

double GripperModel::JointForOpening(double opening_m) const {
  const double open = MaxOpening();
  const double closed = MinOpening();
  const double lo = std::max(closed, 0.0);
  if (!std::isfinite(opening_m) || opening_m < lo - 1e-12 || opening_m > open + 1e-12) {
    throw std::invalid_argument("opening_m must be in [" + Num(lo) + ", " + Num(open) +
                                "] m for gripper " + source + ", got " + Num(opening_m));
  }
  const double s = (open - opening_m) / (open - closed);
  return left_joint.lower_m + s * (left_joint.upper_m - left_joint.lower_m);
}

double GripperModel::FingerLengthBelowPalm() const {
  const Eigen::Vector3d o = X_PT.translation();
  const Eigen::Vector3d z = X_PT.linear().col(2);
  const double palm_bottom = Extent(palm, Eigen::Isometry3d::Identity(), o, z).second;
  const double tips = std::max(Extent(left, LinkPose(left_joint, left_joint.lower_m), o, z).second,
                               Extent(right, LinkPose(right_joint, right_joint.lower_m), o, z).second);
  return tips - palm_bottom;
}

double GripperModel::FingerTipOffsetFromTcp() const {
  const Eigen::Vector3d o = X_PT.translation();
  const Eigen::Vector3d z = X_PT.linear().col(2);
  return std::max(Extent(left, LinkPose(left_joint, left_joint.lower_m), o, z).second,
                  Extent(right, LinkPose(right_joint, right_joint.lower_m), o, z).second);
}

std::vector<PosedGripperBox> GripperBoxesAt(const GripperModel& model,
                                            const Eigen::Isometry3d& X_WT, double opening_m) {
  if (!X_WT.matrix().allFinite()) throw std::invalid_argument("gripper pose X_WT must be finite");
  const double q_left = model.JointForOpening(opening_m);
  const Eigen::Isometry3d X_WP = X_WT * model.X_PT.inverse();
  std::vector<PosedGripperBox> out;
  const auto add = [&](int part, const GripperLink& link, const Eigen::Isometry3d& X_WL) {
    for (const GripperBox& b : link.boxes) out.push_back({part, X_WL * b.X_LB, b.size_m});
  };
  add(kPalmUserIndex, model.palm, X_WP);
  add(kLeftFingerUserIndex, model.left, X_WP * LinkPose(model.left_joint, q_left));
  add(kRightFingerUserIndex, model.right,
      X_WP * LinkPose(model.right_joint, model.mimic_multiplier * q_left));
  return out;
}

std::string DefaultGripperUrdfPath() { return std::string(DBP_ROBOTS_DIR) + "/dbp_2f85.urdf"; }

GripperModel LoadGripperUrdf(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::invalid_argument("gripper URDF '" + path + "' cannot be read");
  std::ostringstream text;
  text << in.rdbuf();
  return ParseGripperUrdf(text.str(), path);
}

// urdfdom's XML parser recurses once per nesting level: refuse deep documents before it sees them
// (a real URDF nests about 4 deep), and absurdly large ones.
constexpr int kMaxUrdfNesting = 64;
constexpr size_t kMaxUrdfBytes = 16u << 20;

void CheckUrdfShape(const std::string& xml, const std::string& source) {
  if (xml.size() > kMaxUrdfBytes) {
    Fail(source, "is " + std::to_string(xml.size()) + " bytes, more than a URDF may be (" +
                     std::to_string(kMaxUrdfBytes) + ")");
  }
  int depth = 0;
  for (size_t i = 0; i + 1 < xml.size(); ++i) {
    if (xml[i] == '<') {
      const char next = xml[i + 1];
      if (next == '/') {
        --depth;
      } else if (next != '?' && next != '!') {
        if (++depth > kMaxUrdfNesting) {
          Fail(source, "nests elements more than " + std::to_string(kMaxUrdfNesting) +
                           " deep (at byte " + std::to_string(i) + ")");
        }
      }
    } else if (xml[i] == '/' && xml[i + 1] == '>') {
      --depth;
    }
  }
}

GripperModel ParseGripperUrdf(const std::string& xml, const std::string& source) {
  CheckUrdfShape(xml, source);
  const urdf::ModelInterfaceSharedPtr model = urdf::parseURDF(xml);
  if (!model) Fail(source, "not a valid URDF (urdf::parseURDF rejected it)");
  const urdf::LinkConstSharedPtr root = model->getRoot();
  if (!root) Fail(source, "URDF has no root link");

  GripperModel m;
  m.source = source;
  m.palm = ConvertLink(*root, source);

  std::vector<urdf::JointSharedPtr> prismatic;
  urdf::JointSharedPtr tcp_joint;
  for (const urdf::JointSharedPtr& j : root->child_joints) {
    if (j->type == urdf::Joint::PRISMATIC) {
      prismatic.push_back(j);
    } else if (j->type == urdf::Joint::FIXED && j->child_link_name == "tcp") {
      tcp_joint = j;
    } else {
      Fail(source, "joint '" + j->name + "' from the palm must be prismatic (a finger) or the "
                   "fixed joint to link 'tcp'");
    }
  }
  if (prismatic.size() != 2) {
    Fail(source, "the palm '" + root->name + "' must have exactly 2 prismatic finger joints, got " +
                     std::to_string(prismatic.size()));
  }
  if (!tcp_joint) Fail(source, "no fixed joint from the palm to a link named 'tcp'");

  urdf::JointSharedPtr actuated, mimic;
  for (const urdf::JointSharedPtr& j : prismatic) (j->mimic ? mimic : actuated) = j;
  if (!actuated || !mimic) {
    Fail(source, "exactly one of the finger joints '" + prismatic[0]->name + "', '" +
                     prismatic[1]->name + "' must carry a <mimic> of the other");
  }
  if (mimic->mimic->joint_name != actuated->name) {
    Fail(source, "joint '" + mimic->name + "' mimics '" + mimic->mimic->joint_name +
                     "', expected '" + actuated->name + "'");
  }
  if (!(mimic->mimic->multiplier > 0.0) || !std::isfinite(mimic->mimic->multiplier)) {
    Fail(source, "joint '" + mimic->name + "' mimic multiplier must be > 0, got " +
                     Num(mimic->mimic->multiplier));
  }
  if (mimic->mimic->offset != 0.0) {
    Fail(source, "joint '" + mimic->name + "' mimic offset must be 0, got " +
                     Num(mimic->mimic->offset));
  }
  m.mimic_multiplier = mimic->mimic->multiplier;

  for (const auto& [joint, link] : {std::pair{actuated, &m.left}, std::pair{mimic, &m.right}}) {
    const urdf::LinkConstSharedPtr child = model->getLink(joint->child_link_name);
    if (!child) Fail(source, "joint '" + joint->name + "' has no child link");
    if (!child->child_joints.empty()) {
      Fail(source, "finger link '" + child->name + "' must not have child joints");
    }
    *link = ConvertLink(*child, source);
  }
  m.left_joint = ConvertJoint(*actuated, source);
  m.right_joint = ConvertJoint(*mimic, source);
  m.X_PT = ToIsometry(tcp_joint->parent_to_joint_origin_transform);

  // The mimic joint's limits must contain the range the coupling drives it through.
  const double r_lo = m.mimic_multiplier * m.left_joint.lower_m;
  const double r_hi = m.mimic_multiplier * m.left_joint.upper_m;
  if (r_lo < m.right_joint.lower_m - 1e-9 || r_hi > m.right_joint.upper_m + 1e-9) {
    Fail(source, "joint '" + mimic->name + "' limits [" + Num(m.right_joint.lower_m) + ", " +
                     Num(m.right_joint.upper_m) + "] do not contain the mimicked range [" +
                     Num(r_lo) + ", " + Num(r_hi) + "]");
  }

  // Closing directions: the actuated finger along +x_T, the mimic finger along -x_T.
  const Eigen::Vector3d x_T = m.X_PT.linear().col(0);
  const Eigen::Vector3d a_left = m.left_joint.X_PJ.linear() * m.left_joint.axis_J;
  const Eigen::Vector3d a_right = m.right_joint.X_PJ.linear() * m.right_joint.axis_J;
  if (a_left.dot(x_T) < 1.0 - kAxisTolerance) {
    Fail(source, "joint '" + m.left_joint.name + "' axis must point along the tcp x axis (the "
                 "closing direction)");
  }
  if (a_right.dot(x_T) > -1.0 + kAxisTolerance) {
    Fail(source, "joint '" + m.right_joint.name + "' axis must point against the tcp x axis");
  }
  const double open = m.MaxOpening();
  const double closed = m.MinOpening();
  if (!(open > 0.0)) {
    Fail(source, "fully open fingers must leave a gap between the pads, got " + Num(open) + " m");
  }
  if (closed < -1e-6 || !(closed < open)) {
    Fail(source, "fully closed fingers must not overlap and must be closer than open, got " +
                     Num(closed) + " m closed, " + Num(open) + " m open");
  }
  return m;
}

void GripperPhysicsOptions::Validate() const {
  auto check = [](const char* name, double v, double lo, double hi, bool open_lo) {
    if (!std::isfinite(v) || v > hi || (open_lo ? v <= lo : v < lo)) {
      throw std::invalid_argument(std::string("gripper physics ") + name + " must be in " +
                                  (open_lo ? "(" : "[") + Num(lo) + ", " + Num(hi) + "], got " +
                                  Num(v));
    }
  };
  check("margin_m", margin_m, 0.0, 0.005, false);
  check("finger_friction", finger_friction, 0.0, 5.0, false);
  check("palm_friction", palm_friction, 0.0, 5.0, false);
  check("mimic_erp", mimic_erp, 0.0, 1.0, true);
}

struct Gripper::Impl {
  btMultiBodyDynamicsWorld* world = nullptr;
  GripperModel model;
  std::unique_ptr<btMultiBody> body;
  std::array<std::unique_ptr<btCompoundShape>, 3> compounds;  // palm, left, right
  std::vector<std::unique_ptr<btBoxShape>> boxes;
  std::array<std::unique_ptr<btMultiBodyLinkCollider>, 3> colliders;
  std::vector<std::unique_ptr<btMultiBodyConstraint>> constraints;
  btMultiBodyJointMotor* motor = nullptr;
  Eigen::Isometry3d X_TPcom = Eigen::Isometry3d::Identity();  // palm COM frame in the TCP frame

  btCompoundShape* MakeShape(int slot, const GripperLink& link, double margin) {
    auto compound = std::make_unique<btCompoundShape>();
    for (const GripperBox& b : link.boxes) {
      auto box = std::make_unique<btBoxShape>(Bt(Eigen::Vector3d(0.5 * b.size_m)));
      box->setMargin(margin);  // keeps the outer size (btBoxShape corrects for the margin)
      const Eigen::Isometry3d X_ComB = Eigen::Translation3d(-link.p_LCom) * b.X_LB;
      compound->addChildShape(Bt(X_ComB), box.get());
      boxes.push_back(std::move(box));
    }
    compounds[slot] = std::move(compound);
    return compounds[slot].get();
  }

  void UpdateColliders() {
    btAlignedObjectArray<btQuaternion> q;
    btAlignedObjectArray<btVector3> v;
    body->forwardKinematics(q, v);
    body->updateCollisionObjectWorldTransforms(q, v);
  }

  void SetJoints(double q_left) {
    body->setJointPos(0, q_left);
    body->setJointPos(1, model.mimic_multiplier * q_left);
    body->setJointVel(0, 0.0);
    body->setJointVel(1, 0.0);
    UpdateColliders();
  }
};

Gripper::Gripper(btMultiBodyDynamicsWorld& world, const GripperModel& model,
                 const Eigen::Isometry3d& X_WT, double opening_m,
                 const GripperPhysicsOptions& options)
    : impl_(std::make_unique<Impl>()) {
  options.Validate();
  const double q0 = model.JointForOpening(opening_m);
  Impl& s = *impl_;
  s.world = &world;
  s.model = model;
  s.X_TPcom = model.X_PT.inverse() * Eigen::Translation3d(model.palm.p_LCom);

  s.body = std::make_unique<btMultiBody>(2, model.palm.mass_kg, Bt(model.palm.inertia_kgm2),
                                         /*fixedBase=*/false, /*canSleep=*/false);
  const std::array<const FingerJoint*, 2> joints = {&model.left_joint, &model.right_joint};
  const std::array<const GripperLink*, 2> links = {&model.left, &model.right};
  for (int i = 0; i < 2; ++i) {
    const FingerJoint& j = *joints[i];
    const GripperLink& l = *links[i];
    // Bullet wants the joint in COM frames: the rotation from the parent (palm COM, aligned with
    // the palm frame) to this link's COM frame (aligned with the joint frame), the pivot seen from
    // the parent's COM, and this COM seen from the pivot.
    const Eigen::Quaterniond rot_parent_to_this(j.X_PJ.linear().transpose());
    s.body->setupPrismatic(i, l.mass_kg, Bt(l.inertia_kgm2), -1,
                           btQuaternion(rot_parent_to_this.x(), rot_parent_to_this.y(),
                                        rot_parent_to_this.z(), rot_parent_to_this.w()),
                           Bt(j.axis_J), Bt(Eigen::Vector3d(j.X_PJ.translation() - model.palm.p_LCom)),
                           Bt(l.p_LCom), /*disableParentCollision=*/true);
  }
  s.body->finalizeMultiDof();
  s.body->setHasSelfCollision(false);
  s.body->setBaseWorldTransform(Bt(Eigen::Isometry3d(X_WT * s.X_TPcom)));
  s.body->setBaseVel(btVector3(0, 0, 0));
  s.body->setBaseOmega(btVector3(0, 0, 0));
  world.addMultiBody(s.body.get());

  const std::array<const GripperLink*, 3> all = {&model.palm, &model.left, &model.right};
  const std::array<int, 3> user = {kPalmUserIndex, kLeftFingerUserIndex, kRightFingerUserIndex};
  for (int slot = 0; slot < 3; ++slot) {
    auto col = std::make_unique<btMultiBodyLinkCollider>(s.body.get(), slot - 1);
    col->setCollisionShape(s.MakeShape(slot, *all[slot], options.margin_m));
    col->setUserIndex(user[slot]);
    col->setFriction(slot == 0 ? options.palm_friction : options.finger_friction);
    col->setRollingFriction(0.0);
    col->setSpinningFriction(0.0);
    // Never asleep: Bullet skips a pair when both sides sleep, and a contact query of the gripper
    // against a settled (sleeping) object would then find nothing.
    col->forceActivationState(DISABLE_DEACTIVATION);
    if (slot == 0) {
      s.body->setBaseCollider(col.get());
    } else {
      s.body->getLink(slot - 1).m_collider = col.get();
    }
    s.colliders[slot] = std::move(col);
  }
  // The kinematic palm needs no contacts with static geometry (neither can move).
  s.body->setBaseDynamicType(btCollisionObject::CF_KINEMATIC_OBJECT);
  s.SetJoints(q0);
  for (int slot = 0; slot < 3; ++slot) {
    const int group = slot == 0 ? int(btBroadphaseProxy::KinematicFilter)
                                : int(btBroadphaseProxy::DefaultFilter);
    const int mask = slot == 0 ? int(btBroadphaseProxy::AllFilter ^ btBroadphaseProxy::StaticFilter ^
                                     btBroadphaseProxy::KinematicFilter)
                               : int(btBroadphaseProxy::AllFilter);
    world.addCollisionObject(s.colliders[slot].get(), group, mask);
  }

  for (int i = 0; i < 2; ++i) {
    auto limit = std::make_unique<btMultiBodyJointLimitConstraint>(
        s.body.get(), i, joints[i]->lower_m, joints[i]->upper_m);
    world.addMultiBodyConstraint(limit.get());
    s.constraints.push_back(std::move(limit));
  }
  // Mimic coupling q_right = m q_left; the gear row is qdot_left + ratio qdot_right = 0.
  auto gear = std::make_unique<btMultiBodyGearConstraint>(
      s.body.get(), 0, s.body.get(), 1, btVector3(0, 0, 0), btVector3(0, 0, 0),
      btMatrix3x3::getIdentity(), btMatrix3x3::getIdentity());
  gear->setGearRatio(-1.0 / model.mimic_multiplier);
  gear->setErp(options.mimic_erp);
  gear->setMaxAppliedImpulse(1e3);
  world.addMultiBodyConstraint(gear.get());
  s.constraints.push_back(std::move(gear));

  auto motor = std::make_unique<btMultiBodyJointMotor>(s.body.get(), 0, 0.0, 0.0);
  s.motor = motor.get();
  world.addMultiBodyConstraint(motor.get());
  s.constraints.push_back(std::move(motor));
}

Gripper::~Gripper() {
  Impl& s = *impl_;
  for (auto& c : s.constraints) s.world->removeMultiBodyConstraint(c.get());
  for (auto& col : s.colliders) s.world->removeCollisionObject(col.get());
  s.world->removeMultiBody(s.body.get());
}

void Gripper::SetPose(const Eigen::Isometry3d& X_WT) {
  Impl& s = *impl_;
  const btTransform x = Bt(Eigen::Isometry3d(X_WT * s.X_TPcom));
  s.body->setBaseWorldTransform(x);
  s.body->setInterpolateBaseWorldTransform(x);
  s.body->setBaseVel(btVector3(0, 0, 0));
  s.body->setBaseOmega(btVector3(0, 0, 0));
  s.UpdateColliders();
}

void Gripper::MoveTo(const Eigen::Isometry3d& X_WT, double dt_s) {
  if (!(dt_s > 0.0) || !std::isfinite(dt_s)) {
    throw std::invalid_argument("Gripper::MoveTo dt_s must be > 0, got " + Num(dt_s));
  }
  Impl& s = *impl_;
  const btTransform from = s.body->getBaseWorldTransform();
  const btTransform to = Bt(Eigen::Isometry3d(X_WT * s.X_TPcom));
  btVector3 v, w;
  btTransformUtil::calculateVelocity(from, to, dt_s, v, w);
  s.body->setBaseWorldTransform(to);
  s.body->setInterpolateBaseWorldTransform(to);
  s.body->setBaseVel(v);
  s.body->setBaseOmega(w);
  s.UpdateColliders();
}

void Gripper::Stop() {
  impl_->body->setBaseVel(btVector3(0, 0, 0));
  impl_->body->setBaseOmega(btVector3(0, 0, 0));
}

Eigen::Isometry3d Gripper::Pose() const {
  return Eig(impl_->body->getBaseWorldTransform()) * impl_->X_TPcom.inverse();
}

void Gripper::SetOpening(double opening_m) {
  impl_->SetJoints(impl_->model.JointForOpening(opening_m));
}

double Gripper::Opening() const {
  return Gap(impl_->model, impl_->body->getJointPos(0), impl_->body->getJointPos(1));
}

double Gripper::ClosingSpeed() const { return impl_->body->getJointVel(0); }

void Gripper::DriveFingers(double speed_mps, double max_force_n, double dt_s) {
  const double effort = impl_->model.left_joint.effort_n;
  if (!std::isfinite(max_force_n) || max_force_n < 0.0 || max_force_n > effort) {
    throw std::invalid_argument("finger max_force_n must be in [0, " + Num(effort) +
                                "] N (URDF effort), got " + Num(max_force_n));
  }
  if (!(dt_s > 0.0) || !std::isfinite(dt_s)) {
    throw std::invalid_argument("finger dt_s must be > 0, got " + Num(dt_s));
  }
  if (!std::isfinite(speed_mps)) {
    throw std::invalid_argument("finger speed_mps must be finite, got " + Num(speed_mps));
  }
  // The motor's limit is an impulse per step.
  impl_->motor->setVelocityTarget(speed_mps);
  impl_->motor->setMaxAppliedImpulse(max_force_n * dt_s);
}

namespace {

struct ContactCollector : btCollisionWorld::ContactResultCallback {
  const btCollisionObject* self = nullptr;
  int part = 0;
  std::vector<GripperContact>* out = nullptr;
  double tolerance = 0.0;

  btScalar addSingleResult(btManifoldPoint& cp, const btCollisionObjectWrapper* w0, int, int,
                           const btCollisionObjectWrapper* w1, int, int) override {
    const btCollisionObject* other =
        w0->getCollisionObject() == self ? w1->getCollisionObject() : w0->getCollisionObject();
    if (other->getUserIndex() < 0) return 0;  // another part of a gripper
    if (cp.getDistance() > tolerance) return 0;  // within the breaking threshold only
    GripperContact c;
    c.part = part;
    c.other = other->getUserIndex();
    c.distance_m = cp.getDistance();
    c.p_W = 0.5 * (Eig(cp.getPositionWorldOnA()) + Eig(cp.getPositionWorldOnB()));
    out->push_back(c);
    return 0;
  }
};

}  // namespace

std::vector<GripperContact> Gripper::Contacts(double tolerance_m) const {
  if (!(tolerance_m >= 0.0 && tolerance_m <= 0.005)) {
    throw std::invalid_argument("contact tolerance_m must be in [0, 0.005], got " +
                                Num(tolerance_m));
  }
  std::vector<GripperContact> out;
  const std::array<int, 3> user = {kPalmUserIndex, kLeftFingerUserIndex, kRightFingerUserIndex};
  for (int slot = 0; slot < 3; ++slot) {
    ContactCollector cb;
    cb.self = impl_->colliders[slot].get();
    cb.part = user[slot];
    cb.out = &out;
    cb.tolerance = tolerance_m;
    cb.m_closestDistanceThreshold = tolerance_m;
    cb.m_collisionFilterGroup = btBroadphaseProxy::AllFilter;
    cb.m_collisionFilterMask = btBroadphaseProxy::AllFilter;
    impl_->world->contactTest(impl_->colliders[slot].get(), cb);
  }
  std::sort(out.begin(), out.end(), [](const GripperContact& a, const GripperContact& b) {
    if (a.part != b.part) return a.part > b.part;  // palm (-1) first, then left, right
    if (a.other != b.other) return a.other < b.other;
    return a.distance_m < b.distance_m;
  });
  return out;
}

std::vector<GripperContact> Gripper::SolverContacts(double tolerance_m) const {
  if (!(tolerance_m >= 0.0 && tolerance_m <= 0.005)) {
    throw std::invalid_argument("contact tolerance_m must be in [0, 0.005], got " +
                                Num(tolerance_m));
  }
  std::vector<GripperContact> out;
  btDispatcher* dispatcher = impl_->world->getDispatcher();
  for (int i = 0; i < dispatcher->getNumManifolds(); ++i) {
    const btPersistentManifold* m = dispatcher->getManifoldByIndexInternal(i);
    const btCollisionObject* a = m->getBody0();
    const btCollisionObject* b = m->getBody1();
    const bool a_ours = a->getUserIndex() < 0;
    const bool b_ours = b->getUserIndex() < 0;
    if (a_ours == b_ours) continue;  // neither or both are gripper parts
    const btCollisionObject* part = a_ours ? a : b;
    const btCollisionObject* other = a_ours ? b : a;
    bool mine = false;
    for (const auto& col : impl_->colliders) mine = mine || col.get() == part;
    if (!mine) continue;  // another gripper's part
    for (int k = 0; k < m->getNumContacts(); ++k) {
      const btManifoldPoint& cp = m->getContactPoint(k);
      if (cp.getDistance() > tolerance_m) continue;
      GripperContact c;
      c.part = part->getUserIndex();
      c.other = other->getUserIndex();
      c.distance_m = cp.getDistance();
      c.p_W = 0.5 * (Eig(cp.getPositionWorldOnA()) + Eig(cp.getPositionWorldOnB()));
      c.impulse_ns = cp.getAppliedImpulse();
      out.push_back(c);
    }
  }
  std::sort(out.begin(), out.end(), [](const GripperContact& x, const GripperContact& y) {
    if (x.part != y.part) return x.part > y.part;
    if (x.other != y.other) return x.other < y.other;
    return x.distance_m < y.distance_m;
  });
  return out;
}

btMultiBody& Gripper::multibody() { return *impl_->body; }
const GripperModel& Gripper::model() const { return impl_->model; }
const btCollisionObject& Gripper::collider(int part) const {
  if (part > kPalmUserIndex || part < kRightFingerUserIndex) {
    throw std::invalid_argument("gripper part must be -1 (palm), -2 or -3 (fingers), got " +
                                std::to_string(part));
  }
  return *impl_->colliders[-part - 1];
}

}  // namespace dbp::sim
