#include "dbp/sim/trial.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>

#include <BulletCollision/BroadphaseCollision/btDbvtBroadphase.h>
#include <BulletCollision/CollisionDispatch/btCollisionDispatcher.h>
#include <BulletCollision/CollisionDispatch/btDefaultCollisionConfiguration.h>
#include <BulletCollision/CollisionShapes/btBoxShape.h>
#include <BulletCollision/CollisionShapes/btCylinderShape.h>
#include <BulletCollision/CollisionShapes/btSphereShape.h>
#include <BulletDynamics/Dynamics/btRigidBody.h>
#include <BulletDynamics/Featherstone/btMultiBody.h>
#include <BulletDynamics/Featherstone/btMultiBodyConstraintSolver.h>
#include <BulletDynamics/Featherstone/btMultiBodyDynamicsWorld.h>
#include <LinearMath/btDefaultMotionState.h>

namespace dbp::sim {
namespace {

std::string Num(double v, int precision = 9) {
  std::ostringstream s;
  s.precision(precision);
  s << v;
  return s.str();
}

std::string Mm(double metres) {
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(1);
  s << metres * 1000.0 << " mm";
  return s.str();
}

void CheckRange(const char* field, double v, double lo, double hi, bool open_lo = false) {
  if (!std::isfinite(v) || v > hi || (open_lo ? v <= lo : v < lo)) {
    throw std::invalid_argument(std::string("trial.") + field + " must be in " +
                                (open_lo ? "(" : "[") + Num(lo) + ", " + Num(hi) + "], got " +
                                Num(v));
  }
}

const char* PartName(int part) {
  switch (part) {
    case kPalmUserIndex: return "palm";
    case kLeftFingerUserIndex: return "left finger";
    case kRightFingerUserIndex: return "right finger";
    default: return "gripper";
  }
}

std::string DescribeContacts(const std::vector<GripperContact>& contacts) {
  std::set<std::pair<int, int>> seen;
  std::ostringstream s;
  bool first = true;
  for (const GripperContact& c : contacts) {
    if (!seen.insert({c.part, c.other}).second) continue;
    if (!first) s << ", ";
    first = false;
    s << PartName(c.part) << " on ";
    if (c.other == 0) {
      s << "the container";
    } else {
      s << "object " << c.other;
    }
  }
  return s.str();
}

struct ObjectRecord {
  btRigidBody* body = nullptr;
  double z0 = 0.0;
};

btVector3 Bt(const Eigen::Vector3d& v) { return btVector3(v.x(), v.y(), v.z()); }

btTransform Bt(const Eigen::Isometry3d& x) {
  const Eigen::Quaterniond q(x.linear());
  return btTransform(btQuaternion(q.x(), q.y(), q.z(), q.w()), Bt(x.translation()));
}

struct Box {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e30);
  Eigen::Vector3d hi = Eigen::Vector3d::Constant(-1e30);
  void Grow(const Box& b) {
    lo = lo.cwiseMin(b.lo);
    hi = hi.cwiseMax(b.hi);
  }
  void Pad(double d) {
    lo.array() -= d;
    hi.array() += d;
  }
  bool Overlaps(const Box& b) const {
    return (lo.array() <= b.hi.array()).all() && (b.lo.array() <= hi.array()).all();
  }
};

Box BoundsOf(const btCollisionObject& obj) {
  btVector3 a, b;
  obj.getCollisionShape()->getAabb(obj.getWorldTransform(), a, b);
  return {Eigen::Vector3d(a.x(), a.y(), a.z()), Eigen::Vector3d(b.x(), b.y(), b.z())};
}

// Holds bodies fixed (static, in the static broadphase group) and gives them back exactly as they
// were (mass, inertia, flags, filter, activation) when destroyed, in reverse order.
class Freezer {
 public:
  explicit Freezer(btMultiBodyDynamicsWorld& world) : world_(world) {}
  ~Freezer() {
    for (auto it = saved_.rbegin(); it != saved_.rend(); ++it) {
      btRigidBody* b = it->body;
      world_.removeRigidBody(b);
      b->setCollisionFlags(it->flags);
      b->setMassProps(it->mass, it->inertia);
      b->updateInertiaTensor();
      b->setLinearVelocity(it->v);
      b->setAngularVelocity(it->w);
      world_.addRigidBody(b, it->group, it->mask);
      b->forceActivationState(it->activation);
      b->activate(true);
    }
  }
  Freezer(const Freezer&) = delete;
  Freezer& operator=(const Freezer&) = delete;

  void Freeze(btRigidBody* b) {
    Saved s;
    s.body = b;
    s.flags = b->getCollisionFlags();
    s.mass = b->getMass();
    s.inertia = b->getLocalInertia();
    s.v = b->getLinearVelocity();
    s.w = b->getAngularVelocity();
    s.group = b->getBroadphaseHandle()->m_collisionFilterGroup;
    s.mask = b->getBroadphaseHandle()->m_collisionFilterMask;
    s.activation = b->getActivationState();
    world_.removeRigidBody(b);
    b->setMassProps(0.0, btVector3(0, 0, 0));
    b->setCollisionFlags(s.flags | btCollisionObject::CF_STATIC_OBJECT);
    b->setLinearVelocity(btVector3(0, 0, 0));
    b->setAngularVelocity(btVector3(0, 0, 0));
    world_.addRigidBody(b, btBroadphaseProxy::StaticFilter,
                        btBroadphaseProxy::AllFilter ^ btBroadphaseProxy::StaticFilter);
    saved_.push_back(s);
  }
  size_t count() const { return saved_.size(); }

 private:
  struct Saved {
    btRigidBody* body = nullptr;
    int flags = 0;
    double mass = 0.0;
    btVector3 inertia, v, w;
    int group = 0;
    int mask = 0;
    int activation = 0;
  };
  btMultiBodyDynamicsWorld& world_;
  std::vector<Saved> saved_;
};

void StepWorld(btMultiBodyDynamicsWorld& world, double dt) {
  // maxSubSteps = 0: exactly one step of dt, no accumulator (which could round to 0 or 2 steps).
  world.stepSimulation(dt, 0, dt);
}

}  // namespace

Eigen::Isometry3d TopDownPose(const Eigen::Vector3d& p_WT, double yaw_rad) {
  Eigen::Isometry3d x = Eigen::Isometry3d::Identity();
  x.linear() = (Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  x.translation() = p_WT;
  return x;
}

WorldGrasp ToWorldGrasp(const Grasp& grasp, const Eigen::Isometry3d& X_WC) {
  if (!grasp.p_CG.allFinite() || !grasp.R_CG.allFinite()) {
    throw std::invalid_argument("grasp p_CG and R_CG must be finite");
  }
  if (!(grasp.width_m > 0.0) || !std::isfinite(grasp.width_m)) {
    throw std::invalid_argument("grasp width_m must be > 0, got " + Num(grasp.width_m));
  }
  if (!X_WC.matrix().allFinite()) throw std::invalid_argument("camera pose X_WC must be finite");
  const Eigen::Vector3d x_W = X_WC.linear() * grasp.R_CG.col(0);
  const double horizontal = std::hypot(x_W.x(), x_W.y());
  if (!(horizontal > std::sin(10.0 * M_PI / 180.0) * x_W.norm())) {
    throw std::invalid_argument(
        "grasp closing axis is within 10 degrees of vertical in the world (R_CG x axis seen "
        "through X_WC): no top-down grasp closes along it");
  }
  WorldGrasp out;
  out.p_WG = X_WC * grasp.p_CG;
  out.yaw_rad = std::atan2(x_W.y(), x_W.x());
  out.width_m = grasp.width_m;
  return out;
}

const char* ToString(TrialOutcome outcome) {
  switch (outcome) {
    case TrialOutcome::kSuccess: return "success";
    case TrialOutcome::kCollisionOnDescent: return "collision_on_descent";
    case TrialOutcome::kEmptyGrasp: return "empty_grasp";
    case TrialOutcome::kSlipped: return "slipped";
    case TrialOutcome::kOutOfReach: return "out_of_reach";
    case TrialOutcome::kInitialCollision: return "initial_collision";
  }
  return "unknown";
}

TrialOutcome ParseTrialOutcome(const std::string& text, const std::string& field) {
  for (TrialOutcome o : {TrialOutcome::kSuccess, TrialOutcome::kCollisionOnDescent,
                         TrialOutcome::kEmptyGrasp, TrialOutcome::kSlipped,
                         TrialOutcome::kOutOfReach, TrialOutcome::kInitialCollision}) {
    if (text == ToString(o)) return o;
  }
  throw std::invalid_argument(field + " must be one of success, collision_on_descent, "
                              "empty_grasp, slipped, out_of_reach, initial_collision; got '" +
                              text + "'");
}

const char* ToString(DescentContactPolicy policy) {
  switch (policy) {
    case DescentContactPolicy::kStop: return "stop";
    case DescentContactPolicy::kAbort: return "abort";
    case DescentContactPolicy::kPush: return "push";
  }
  return "?";
}

DescentContactPolicy ParseDescentContactPolicy(const std::string& text, const std::string& field) {
  for (DescentContactPolicy p :
       {DescentContactPolicy::kStop, DescentContactPolicy::kAbort, DescentContactPolicy::kPush}) {
    if (text == ToString(p)) return p;
  }
  throw std::invalid_argument(field + ": expected stop, abort or push, got '" + text + "'");
}

void TrialOptions::Validate() const {
  CheckRange("time_step_s", time_step_s, 1e-4, 0.02);
  CheckRange("descent_step_m", descent_step_m, 0.0, 0.002, true);
  CheckRange("start_clearance_m", start_clearance_m, 0.001, 1.0);
  if (start_height_m && !std::isfinite(*start_height_m)) {
    throw std::invalid_argument("trial.start_height_m must be finite, got " +
                                Num(*start_height_m));
  }
  if (on_descent_contact != DescentContactPolicy::kStop &&
      on_descent_contact != DescentContactPolicy::kAbort &&
      on_descent_contact != DescentContactPolicy::kPush) {
    throw std::invalid_argument("trial.on_descent_contact must be kStop, kAbort or kPush, got " +
                                std::to_string(static_cast<int>(on_descent_contact)));
  }
  CheckRange("descent_speed_mps", descent_speed_mps, 0.0, 1.0, true);
  CheckRange("push_force_limit_n", push_force_limit_n, 0.0, 1e4, true);
  CheckRange("floor_contact_height_m", floor_contact_height_m, 0.0, 0.05);
  CheckRange("closing_speed_mps", closing_speed_mps, 0.0, 10.0, true);
  CheckRange("grip_force_n", grip_force_n, 0.0, 1e4);
  CheckRange("stall_speed_mps", stall_speed_mps, 0.0, 0.05, true);
  if (stall_steps < 1 || stall_steps > 1000) {
    throw std::invalid_argument("trial.stall_steps must be in [1, 1000], got " +
                                std::to_string(stall_steps));
  }
  CheckRange("max_close_time_s", max_close_time_s, 0.0, 10.0, true);
  CheckRange("squeeze_time_s", squeeze_time_s, 0.0, 2.0);
  CheckRange("lift_height_m", lift_height_m, 0.0, 2.0, true);
  CheckRange("lift_time_s", lift_time_s, 0.0, 20.0, true);
  CheckRange("hold_time_s", hold_time_s, 0.0, 20.0);
  CheckRange("success_lift_m", success_lift_m, 0.0, lift_height_m, true);
  CheckRange("min_finger_gap_m", min_finger_gap_m, 0.0, 0.05);
  CheckRange("dynamic_margin_m", dynamic_margin_m, 0.0, 1.0);
  if (reach_xy_m) {
    if (reach_xy_m->isEmpty() || !reach_xy_m->min().allFinite() ||
        !reach_xy_m->max().allFinite()) {
      throw std::invalid_argument("trial.reach_xy_m must be a finite, non-empty box");
    }
  }
  try {
    gripper.Validate();
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("trial.") + e.what());
  }
}

TrialResult RunTrial(btMultiBodyDynamicsWorld& world, const GripperModel& model,
                     const WorldGrasp& grasp, const TrialOptions& options) {
  const auto wall_start = std::chrono::steady_clock::now();
  options.Validate();
  if (!grasp.p_WG.allFinite() || !std::isfinite(grasp.yaw_rad) || !std::isfinite(grasp.width_m)) {
    throw std::invalid_argument("grasp p_WG, yaw_rad and width_m must be finite");
  }
  if (!(grasp.width_m > 0.0)) {
    throw std::invalid_argument("grasp width_m must be > 0, got " + Num(grasp.width_m));
  }
  const FingerJoint& joint = model.left_joint;
  if (options.closing_speed_mps > joint.velocity_mps) {
    throw std::invalid_argument("trial.closing_speed_mps must not exceed the URDF velocity " +
                                Num(joint.velocity_mps) + " m/s of joint '" + joint.name +
                                "', got " + Num(options.closing_speed_mps));
  }
  if (options.grip_force_n > joint.effort_n) {
    throw std::invalid_argument("trial.grip_force_n must not exceed the URDF effort " +
                                Num(joint.effort_n) + " N of joint '" + joint.name + "', got " +
                                Num(options.grip_force_n));
  }
  const double force = options.grip_force_n > 0.0 ? options.grip_force_n : joint.effort_n;
  const double dt = options.time_step_s;

  TrialResult r;
  r.target_z_m = grasp.p_WG.z();
  auto finish = [&](TrialOutcome outcome, std::string reason) {
    r.outcome = outcome;
    r.reason = std::move(reason);
    r.wall_time_ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - wall_start)
            .count();
    return r;
  };

  const double stroke = model.MaxOpening();
  const double closed = std::max(0.0, model.MinOpening());
  if (grasp.width_m > stroke + 1e-9) {
    return finish(TrialOutcome::kOutOfReach, "the opening " + Mm(grasp.width_m) +
                                                 " is wider than the stroke " + Mm(stroke));
  }
  if (grasp.width_m < closed) {
    return finish(TrialOutcome::kOutOfReach, "the opening " + Mm(grasp.width_m) +
                                                 " is narrower than the closed fingers " +
                                                 Mm(closed));
  }
  if (options.reach_xy_m && !options.reach_xy_m->contains(grasp.p_WG.head<2>())) {
    return finish(TrialOutcome::kOutOfReach,
                  "the grasp centre (" + Num(grasp.p_WG.x(), 4) + ", " + Num(grasp.p_WG.y(), 4) +
                      ") m is outside the container's interior");
  }

  // The objects (user index >= 1) and the highest point of everything but the gripper.
  std::map<int, ObjectRecord> objects;
  double top_z = 0.0;
  const btCollisionObjectArray& all = world.getCollisionObjectArray();
  for (int i = 0; i < all.size(); ++i) {
    btCollisionObject* obj = all[i];
    const int id = obj->getUserIndex();
    if (id < 0) continue;
    btVector3 lo, hi;
    obj->getCollisionShape()->getAabb(obj->getWorldTransform(), lo, hi);
    if (std::isfinite(hi.z()) && hi.z() < 1e3) top_z = std::max(top_z, double(hi.z()));
    if (id >= 1) {
      if (btRigidBody* body = btRigidBody::upcast(obj)) {
        objects[id] = {body, body->getCenterOfMassPosition().z()};
      }
    }
  }

  const double tip_offset = model.FingerTipOffsetFromTcp();
  r.start_z_m = options.start_height_m
                    ? *options.start_height_m
                    : std::max(top_z + options.start_clearance_m + tip_offset, grasp.p_WG.z());
  const Eigen::Vector3d start(grasp.p_WG.x(), grasp.p_WG.y(), r.start_z_m);
  Gripper gripper(world, model, TopDownPose(start, grasp.yaw_rad), grasp.width_m, options.gripper);
  gripper.multibody().wakeUp();

  // 1. The open gripper at its start pose.
  r.contacts = gripper.Contacts();
  r.stop_z_m = r.start_z_m;
  if (!r.contacts.empty()) {
    return finish(TrialOutcome::kInitialCollision,
                  "the open gripper at z = " + Mm(r.start_z_m) + " already touches: " +
                      DescribeContacts(r.contacts));
  }

  // 2. Descend in equal steps of at most descent_step_m, checking contacts at each; the world is
  // not stepped (it is settled, and nothing touches the gripper until a contact stops it).
  const double drop = std::max(0.0, r.start_z_m - grasp.p_WG.z());
  const int n = static_cast<int>(std::ceil(drop / options.descent_step_m - 1e-9));
  double z = r.start_z_m;
  for (int i = 1; i <= n; ++i) {
    const double zi = r.start_z_m - drop * i / n;
    gripper.SetPose(TopDownPose({grasp.p_WG.x(), grasp.p_WG.y(), zi}, grasp.yaw_rad));
    ++r.descent_checks;
    std::vector<GripperContact> contacts = gripper.Contacts();
    if (contacts.empty()) {
      z = zi;
      continue;
    }
    r.contacts = std::move(contacts);
    for (const GripperContact& c : r.contacts) {
      if (c.other != 0 || c.p_W.z() > options.floor_contact_height_m) r.descent_blocked = true;
    }
    break;
  }
  const bool push = options.on_descent_contact == DescentContactPolicy::kPush;
  // Only a contact with something other than the floor starts a push (finger tips touching
  // down end the descent as usual).
  const bool push_on = push && r.descent_blocked && z > grasp.p_WG.z();
  if (!push_on) {
    r.stop_z_m = z;
    gripper.SetPose(TopDownPose({grasp.p_WG.x(), grasp.p_WG.y(), z}, grasp.yaw_rad));
  }
  if (push_on) r.descent_blocked = false;  // decided by the push below
  std::string blocked_reason =
      r.descent_blocked ? "the descent stopped at z = " + Mm(z) + ", " +
                              Mm(z - grasp.p_WG.z()) + " above the reach, on contact: " +
                              DescribeContacts(r.contacts)
                        : "";
  if (r.descent_blocked && options.on_descent_contact == DescentContactPolicy::kAbort) {
    return finish(TrialOutcome::kCollisionOnDescent, blocked_reason + " (aborted)");
  }

  // Objects near the gripper's path take part in the physics (awake); by option the others are
  // held fixed for the trial and given back afterwards. With a push still to come the path runs
  // down to the reach.
  Freezer freezer(world);
  {
    Box region;
    auto grow = [&] {
      for (int part : {kPalmUserIndex, kLeftFingerUserIndex, kRightFingerUserIndex}) {
        region.Grow(BoundsOf(gripper.collider(part)));
      }
    };
    grow();
    if (push_on) {
      gripper.SetPose(TopDownPose(grasp.p_WG, grasp.yaw_rad));
      grow();
      gripper.SetPose(TopDownPose({grasp.p_WG.x(), grasp.p_WG.y(), z}, grasp.yaw_rad));
    }
    region.hi.z() += options.lift_height_m;
    region.Pad(options.dynamic_margin_m);
    for (auto& [id, rec] : objects) {
      if (BoundsOf(*rec.body).Overlaps(region)) {
        rec.body->activate(true);
      } else if (options.freeze_distant_objects) {
        freezer.Freeze(rec.body);
      }
    }
    r.frozen_objects = static_cast<int>(freezer.count());
  }

  // 2b. kPush: move on to the reach with the physics stepped, under the force guard.
  if (push_on) {
    const double dz = options.descent_speed_mps * dt;
    const int steps = std::max(1, static_cast<int>(std::ceil((z - grasp.p_WG.z()) / dz - 1e-9)));
    const double z_first = z;
    double z_at = z;
    r.contacts.clear();
    for (int k = 1; k <= steps; ++k) {
      const double zk = z_first - (z_first - grasp.p_WG.z()) * k / steps;
      gripper.MoveTo(TopDownPose({grasp.p_WG.x(), grasp.p_WG.y(), zk}, grasp.yaw_rad), dt);
      StepWorld(world, dt);
      ++r.steps;
      z_at = zk;
      std::vector<GripperContact> contacts = gripper.SolverContacts(0.0);
      double impulse = 0.0;
      bool wall = false, floor = false;
      for (const GripperContact& c : contacts) {
        if (c.other == 0 && c.p_W.z() <= options.floor_contact_height_m) {
          floor = true;
          continue;
        }
        impulse += std::max(0.0, c.impulse_ns);
        if (c.other == 0) wall = true;
      }
      const double force = impulse / dt;
      if (floor && !wall && !(force > options.push_force_limit_n)) {
        r.contacts = std::move(contacts);
        break;  // the finger tips touched down: a normal stop
      }
      if (wall || force > options.push_force_limit_n) {
        r.descent_blocked = true;
        r.contacts = std::move(contacts);
        std::ostringstream why;
        why << "the descent stopped at z = " << Mm(zk) << ", " << Mm(zk - grasp.p_WG.z())
            << " above the reach, " << (wall ? "on the container" : "on the force guard")
            << " (" << Num(force, 3) << " N): " << DescribeContacts(r.contacts);
        blocked_reason = why.str();
        break;
      }
    }
    z = z_at;
    r.stop_z_m = z;
    gripper.Stop();
  }

  // 3. Close until the fingers stall: slowly, so the stalled motor stays under its force cap.
  const double min_gap = model.MinOpening();
  gripper.DriveFingers(options.closing_speed_mps, force, dt);
  const int max_close = static_cast<int>(std::ceil(options.max_close_time_s / dt));
  const int window = options.stall_steps;
  std::vector<double> gaps;  // opening after each closing step
  gaps.reserve(max_close);
  for (int k = 0; k < max_close; ++k) {
    StepWorld(world, dt);
    ++r.steps;
    gaps.push_back(gripper.Opening());
    if (gaps.back() <= min_gap + 1e-4) break;
    if (k >= window &&
        gaps[k - window] - gaps[k] < options.stall_speed_mps * window * dt) {
      break;
    }
  }
  r.gap_after_close_m = gripper.Opening();
  if (r.gap_after_close_m <= options.min_finger_gap_m) {
    r.gap_at_end_m = r.gap_after_close_m;
    if (r.descent_blocked) {
      return finish(TrialOutcome::kCollisionOnDescent,
                    blocked_reason + "; the fingers then closed on nothing");
    }
    return finish(TrialOutcome::kEmptyGrasp, "the fingers closed to " +
                                                 Mm(r.gap_after_close_m) +
                                                 " at z = " + Mm(z) + ": nothing between them");
  }

  // Squeeze with exactly the grip force: a fast target speed makes the force cap the limit.
  gripper.DriveFingers(joint.velocity_mps, force, dt);
  const int squeeze = static_cast<int>(std::lround(options.squeeze_time_s / dt));
  for (int k = 0; k < squeeze; ++k) {
    StepWorld(world, dt);
    ++r.steps;
  }

  // 4. Lift along a smooth profile (zero speed at both ends), then hold.
  const int lift = std::max(1, static_cast<int>(std::lround(options.lift_time_s / dt)));
  for (int k = 1; k <= lift; ++k) {
    const double t = double(k) / lift;
    const double s = t * t * (3.0 - 2.0 * t);
    gripper.MoveTo(TopDownPose({grasp.p_WG.x(), grasp.p_WG.y(), z + options.lift_height_m * s},
                               grasp.yaw_rad),
                   dt);
    StepWorld(world, dt);
    ++r.steps;
  }
  const Eigen::Isometry3d top =
      TopDownPose({grasp.p_WG.x(), grasp.p_WG.y(), z + options.lift_height_m}, grasp.yaw_rad);
  const int hold = static_cast<int>(std::lround(options.hold_time_s / dt));
  for (int k = 0; k < hold; ++k) {
    gripper.MoveTo(top, dt);
    StepWorld(world, dt);
    ++r.steps;
  }
  gripper.Stop();

  // 5. Judge: raised >= success_lift_m and touching a finger, with the pads apart.
  r.gap_at_end_m = gripper.Opening();
  std::set<int> touching;
  for (const GripperContact& c : gripper.SolverContacts(0.001)) {
    if (c.part != kPalmUserIndex && c.other >= 1) touching.insert(c.other);
  }
  double best_rise = -1e30;
  for (const auto& [id, rec] : objects) {
    const double rise = rec.body->getCenterOfMassPosition().z() - rec.z0;
    if (touching.count(id)) best_rise = std::max(best_rise, rise);
    if (rise >= options.success_lift_m && touching.count(id)) r.held_ids.push_back(id);
  }
  if (!r.held_ids.empty() && r.gap_at_end_m > options.min_finger_gap_m) {
    std::ostringstream s;
    s << "lifted object" << (r.held_ids.size() > 1 ? "s" : "");
    for (size_t i = 0; i < r.held_ids.size(); ++i) s << (i ? ", " : " ") << r.held_ids[i];
    s << " by " << Mm(options.lift_height_m) << " and held it " << options.hold_time_s
      << " s with the pads " << Mm(r.gap_at_end_m) << " apart";
    return finish(TrialOutcome::kSuccess, s.str());
  }
  r.held_ids.clear();
  std::string what;
  if (touching.empty()) {
    what = "the fingers closed to " + Mm(r.gap_after_close_m) +
           " on something that was not lifted with them";
  } else {
    what = "the object between the fingers rose only " + Mm(std::max(0.0, best_rise));
  }
  if (r.descent_blocked) {
    return finish(TrialOutcome::kCollisionOnDescent, blocked_reason + "; then " + what);
  }
  return finish(TrialOutcome::kSlipped, what);
}

// ---------------------------------------------------------------------------------------------

struct GraspBench::Impl {
  btDefaultCollisionConfiguration config;
  btCollisionDispatcher dispatcher{&config};
  btDbvtBroadphase broadphase;
  btMultiBodyConstraintSolver solver;
  std::unique_ptr<btMultiBodyDynamicsWorld> world;
  std::vector<std::unique_ptr<btCollisionShape>> shapes;
  std::vector<std::unique_ptr<btDefaultMotionState>> states;
  std::vector<std::unique_ptr<btRigidBody>> bodies;  // [0] = floor
  double dt = 1.0 / 240.0;

  int Add(std::unique_ptr<btCollisionShape> shape, const Eigen::Isometry3d& X_WO, double mass,
          double friction, bool round) {
    if (!(mass > 0.0) || !std::isfinite(mass)) {
      throw std::invalid_argument("GraspBench object mass_kg must be > 0, got " + Num(mass));
    }
    if (!(friction >= 0.0 && friction <= 10.0)) {
      throw std::invalid_argument("GraspBench object friction must be in [0, 10], got " +
                                  Num(friction));
    }
    if (!X_WO.matrix().allFinite()) {
      throw std::invalid_argument("GraspBench object pose X_WO must be finite");
    }
    btVector3 inertia(0, 0, 0);
    shape->calculateLocalInertia(mass, inertia);
    auto state = std::make_unique<btDefaultMotionState>(Bt(X_WO));
    btRigidBody::btRigidBodyConstructionInfo info(mass, state.get(), shape.get(), inertia);
    info.m_friction = friction;
    info.m_restitution = 0.0;
    if (round) {
      // Round objects roll for seconds without a little rolling friction (SIM-NOTES).
      info.m_rollingFriction = 0.001;
      info.m_spinningFriction = 0.001;
    }
    auto body = std::make_unique<btRigidBody>(info);
    const int id = static_cast<int>(bodies.size());  // floor is [0], so the new id is 1 + index
    body->setUserIndex(id);
    world->addRigidBody(body.get());
    shapes.push_back(std::move(shape));
    states.push_back(std::move(state));
    bodies.push_back(std::move(body));
    return id;
  }
};

GraspBench::GraspBench(double floor_half_size_m) : impl_(std::make_unique<Impl>()) {
  if (!(floor_half_size_m > 0.0 && floor_half_size_m <= 100.0)) {
    throw std::invalid_argument("GraspBench floor_half_size_m must be in (0, 100], got " +
                                Num(floor_half_size_m));
  }
  Impl& s = *impl_;
  s.world = std::make_unique<btMultiBodyDynamicsWorld>(&s.dispatcher, &s.broadphase, &s.solver,
                                                       &s.config);
  s.world->setGravity(btVector3(0, 0, -9.81));
  s.world->getSolverInfo().m_numIterations = 50;
  auto floor = std::make_unique<btBoxShape>(btVector3(floor_half_size_m, floor_half_size_m, 0.05));
  floor->setMargin(0.001);
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = Eigen::Vector3d(0, 0, -0.05);
  auto state = std::make_unique<btDefaultMotionState>(Bt(X));
  btRigidBody::btRigidBodyConstructionInfo info(0.0, state.get(), floor.get());
  info.m_friction = 0.5;
  auto body = std::make_unique<btRigidBody>(info);
  body->setUserIndex(0);
  s.world->addRigidBody(body.get());
  s.shapes.push_back(std::move(floor));
  s.states.push_back(std::move(state));
  s.bodies.push_back(std::move(body));
}

GraspBench::~GraspBench() {
  for (auto it = impl_->bodies.rbegin(); it != impl_->bodies.rend(); ++it) {
    impl_->world->removeRigidBody(it->get());
  }
}

int GraspBench::AddBox(const Eigen::Vector3d& size_m, const Eigen::Isometry3d& X_WO,
                       double mass_kg, double friction) {
  if (!(size_m.minCoeff() > 0.0) || !size_m.allFinite()) {
    throw std::invalid_argument("GraspBench box size_m must be > 0 on every side");
  }
  auto shape = std::make_unique<btBoxShape>(Bt(Eigen::Vector3d(0.5 * size_m)));
  shape->setMargin(0.001);
  return impl_->Add(std::move(shape), X_WO, mass_kg, friction, false);
}

int GraspBench::AddCylinder(double diameter_m, double length_m, const Eigen::Isometry3d& X_WO,
                            double mass_kg, double friction) {
  if (!(diameter_m > 0.0 && length_m > 0.0) || !std::isfinite(diameter_m) ||
      !std::isfinite(length_m)) {
    throw std::invalid_argument("GraspBench cylinder diameter_m and length_m must be > 0, got " +
                                Num(diameter_m) + ", " + Num(length_m));
  }
  auto shape = std::make_unique<btCylinderShapeZ>(
      btVector3(0.5 * diameter_m, 0.5 * diameter_m, 0.5 * length_m));
  shape->setMargin(0.001);
  return impl_->Add(std::move(shape), X_WO, mass_kg, friction, true);
}

int GraspBench::AddSphere(double diameter_m, const Eigen::Isometry3d& X_WO, double mass_kg,
                          double friction) {
  if (!(diameter_m > 0.0) || !std::isfinite(diameter_m)) {
    throw std::invalid_argument("GraspBench sphere diameter_m must be > 0, got " +
                                Num(diameter_m));
  }
  return impl_->Add(std::make_unique<btSphereShape>(0.5 * diameter_m), X_WO, mass_kg, friction,
                    true);
}

int GraspBench::Settle(int max_steps) {
  int quiet = 0;
  int k = 0;
  for (; k < max_steps && quiet < 12; ++k) {
    StepWorld(*impl_->world, impl_->dt);
    bool still = true;
    for (size_t i = 1; i < impl_->bodies.size(); ++i) {
      const btRigidBody& b = *impl_->bodies[i];
      if (b.getLinearVelocity().length() > 0.005 || b.getAngularVelocity().length() > 0.05) {
        still = false;
      }
    }
    quiet = still ? quiet + 1 : 0;
  }
  return k;
}

void GraspBench::Step(int steps) {
  for (int k = 0; k < steps; ++k) StepWorld(*impl_->world, impl_->dt);
}

btMultiBodyDynamicsWorld& GraspBench::world() { return *impl_->world; }

int GraspBench::object_count() const { return static_cast<int>(impl_->bodies.size()) - 1; }

btRigidBody& GraspBench::object_body(int id) {
  if (id < 1 || id > object_count()) {
    throw std::invalid_argument("GraspBench object id must be in [1, " +
                                std::to_string(object_count()) + "], got " + std::to_string(id));
  }
  return *impl_->bodies[id];
}

Eigen::Isometry3d GraspBench::ObjectPose(int id) const {
  if (id < 1 || id > object_count()) {
    throw std::invalid_argument("GraspBench object id must be in [1, " +
                                std::to_string(object_count()) + "], got " + std::to_string(id));
  }
  const btTransform& t = impl_->bodies[id]->getWorldTransform();
  Eigen::Isometry3d x = Eigen::Isometry3d::Identity();
  const btQuaternion q = t.getRotation();
  x.linear() = Eigen::Quaterniond(q.w(), q.x(), q.y(), q.z()).normalized().toRotationMatrix();
  x.translation() = Eigen::Vector3d(t.getOrigin().x(), t.getOrigin().y(), t.getOrigin().z());
  return x;
}

}  // namespace dbp::sim
