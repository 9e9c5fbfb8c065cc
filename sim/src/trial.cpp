#include "dbp/sim/trial.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>

#include <BulletCollision/CollisionDispatch/btCollisionWorld.h>
#include <BulletCollision/CollisionShapes/btCollisionShape.h>
#include <BulletDynamics/Dynamics/btRigidBody.h>
#include <BulletDynamics/Featherstone/btMultiBody.h>
#include <BulletDynamics/Featherstone/btMultiBodyDynamicsWorld.h>

#include "freezer.h"

namespace dbp::sim {
namespace {

using internal::Freezer;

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
  CheckRange("clear_margin_m", clear_margin_m, 0.0, 1.0);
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

namespace {

// One trial, phase by phase. A phase that ends the trial returns false; result_ then holds the
// outcome.
class TrialRun {
 public:
  TrialRun(btMultiBodyDynamicsWorld& world, const GripperModel& model, const WorldGrasp& grasp,
           const TrialOptions& options)
      : world_(world), model_(model), grasp_(grasp), options_(options), dt_(options.time_step_s) {
    const FingerJoint& joint = model.left_joint;
    force_ = options.grip_force_n > 0.0 ? options.grip_force_n : joint.effort_n;
    r_.target_z_m = grasp.p_WG.z();
  }

  TrialResult Run() {
    if (!InReach()) return r_;
    ScanObjects();
    const double tip_offset = model_.FingerTipOffsetFromTcp();
    r_.start_z_m =
        options_.start_height_m
            ? *options_.start_height_m
            : std::max(top_z_ + options_.start_clearance_m + tip_offset, grasp_.p_WG.z());
    Gripper gripper(world_, model_, PoseAt(r_.start_z_m), grasp_.width_m, options_.gripper);
    gripper.multibody().wakeUp();
    if (!Descend(gripper)) return r_;
    Freezer freezer(world_);
    FreezeOutsidePath(gripper, freezer);
    if (push_on_) Push(gripper);
    if (!Close(gripper)) return r_;
    Squeeze(gripper);
    LiftAndHold(gripper, freezer);
    Judge(gripper);
    return r_;
  }

 private:
  Eigen::Isometry3d PoseAt(double z) const {
    return TopDownPose({grasp_.p_WG.x(), grasp_.p_WG.y(), z}, grasp_.yaw_rad);
  }
  void Step() {
    StepWorld(world_, dt_);
    ++r_.steps;
  }
  bool Finish(TrialOutcome outcome, std::string reason) {
    r_.outcome = outcome;
    r_.reason = std::move(reason);
    r_.wall_time_ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start_)
            .count();
    return false;
  }
  Box GripperBounds(Gripper& gripper) const {
    Box b;
    for (int part : {kPalmUserIndex, kLeftFingerUserIndex, kRightFingerUserIndex}) {
      b.Grow(BoundsOf(gripper.collider(part)));
    }
    return b;
  }

  // The opening within the stroke and the centre inside the container.
  bool InReach() {
    const double stroke = model_.MaxOpening();
    const double closed = std::max(0.0, model_.MinOpening());
    if (grasp_.width_m > stroke + 1e-9) {
      return Finish(TrialOutcome::kOutOfReach, "the opening " + Mm(grasp_.width_m) +
                                                   " is wider than the stroke " + Mm(stroke));
    }
    if (grasp_.width_m < closed) {
      return Finish(TrialOutcome::kOutOfReach, "the opening " + Mm(grasp_.width_m) +
                                                   " is narrower than the closed fingers " +
                                                   Mm(closed));
    }
    if (options_.reach_xy_m && !options_.reach_xy_m->contains(grasp_.p_WG.head<2>())) {
      return Finish(TrialOutcome::kOutOfReach, "the grasp centre (" + Num(grasp_.p_WG.x(), 4) +
                                                   ", " + Num(grasp_.p_WG.y(), 4) +
                                                   ") m is outside the container's interior");
    }
    return true;
  }

  // The objects (user index >= 1) and the highest point of everything but the gripper.
  void ScanObjects() {
    const btCollisionObjectArray& all = world_.getCollisionObjectArray();
    for (int i = 0; i < all.size(); ++i) {
      btCollisionObject* obj = all[i];
      const int id = obj->getUserIndex();
      if (id < 0) continue;
      btVector3 lo, hi;
      obj->getCollisionShape()->getAabb(obj->getWorldTransform(), lo, hi);
      if (std::isfinite(hi.z()) && hi.z() < 1e3) top_z_ = std::max(top_z_, double(hi.z()));
      if (id >= 1) {
        if (btRigidBody* body = btRigidBody::upcast(obj)) {
          objects_[id] = {body, body->getCenterOfMassPosition().z()};
        }
      }
    }
  }

  // 1. The open gripper at its start pose, then 2. the descent in equal steps of at most
  // descent_step_m, checking contacts at each; the world is not stepped (it is settled, and
  // nothing touches the gripper until a contact stops it).
  bool Descend(Gripper& gripper) {
    r_.contacts = gripper.Contacts();
    r_.stop_z_m = r_.start_z_m;
    if (!r_.contacts.empty()) {
      return Finish(TrialOutcome::kInitialCollision,
                    "the open gripper at z = " + Mm(r_.start_z_m) +
                        " already touches: " + DescribeContacts(r_.contacts));
    }
    const double drop = std::max(0.0, r_.start_z_m - grasp_.p_WG.z());
    const int n = static_cast<int>(std::ceil(drop / options_.descent_step_m - 1e-9));
    z_ = r_.start_z_m;
    for (int i = 1; i <= n; ++i) {
      const double zi = r_.start_z_m - drop * i / n;
      gripper.SetPose(PoseAt(zi));
      ++r_.descent_checks;
      std::vector<GripperContact> contacts = gripper.Contacts();
      if (contacts.empty()) {
        z_ = zi;
        continue;
      }
      r_.contacts = std::move(contacts);
      for (const GripperContact& c : r_.contacts) {
        if (c.other != 0 || c.p_W.z() > options_.floor_contact_height_m) r_.descent_blocked = true;
      }
      break;
    }
    // Only a contact with something other than the floor starts a push (finger tips touching
    // down end the descent as usual).
    push_on_ = options_.on_descent_contact == DescentContactPolicy::kPush && r_.descent_blocked &&
               z_ > grasp_.p_WG.z();
    if (push_on_) {
      r_.descent_blocked = false;  // decided by the push
    } else {
      r_.stop_z_m = z_;
      gripper.SetPose(PoseAt(z_));
    }
    if (r_.descent_blocked) {
      blocked_reason_ = "the descent stopped at z = " + Mm(z_) + ", " + Mm(z_ - grasp_.p_WG.z()) +
                        " above the reach, on contact: " + DescribeContacts(r_.contacts);
      if (options_.on_descent_contact == DescentContactPolicy::kAbort) {
        return Finish(TrialOutcome::kCollisionOnDescent, blocked_reason_ + " (aborted)");
      }
    }
    return true;
  }

  // Objects near the gripper's path take part in the physics (awake); by option the others are
  // held fixed for the trial and given back afterwards. With a push still to come the path runs
  // down to the reach.
  void FreezeOutsidePath(Gripper& gripper, Freezer& freezer) {
    Box region = GripperBounds(gripper);
    if (push_on_) {
      gripper.SetPose(TopDownPose(grasp_.p_WG, grasp_.yaw_rad));
      region.Grow(GripperBounds(gripper));
      gripper.SetPose(PoseAt(z_));
    }
    region.hi.z() += options_.lift_height_m;
    region.Pad(options_.dynamic_margin_m);
    for (auto& [id, rec] : objects_) {
      if (BoundsOf(*rec.body).Overlaps(region)) {
        rec.body->activate(true);
      } else if (options_.freeze_distant_objects) {
        freezer.Freeze(rec.body);
      }
    }
    r_.frozen_objects = static_cast<int>(freezer.count());
  }

  // 2b. kPush: move on to the reach with the physics stepped, under the force guard.
  void Push(Gripper& gripper) {
    const double dz = options_.descent_speed_mps * dt_;
    const int steps = std::max(1, static_cast<int>(std::ceil((z_ - grasp_.p_WG.z()) / dz - 1e-9)));
    const double z_first = z_;
    r_.contacts.clear();
    for (int k = 1; k <= steps; ++k) {
      const double zk = z_first - (z_first - grasp_.p_WG.z()) * k / steps;
      gripper.MoveTo(PoseAt(zk), dt_);
      Step();
      z_ = zk;
      std::vector<GripperContact> contacts = gripper.SolverContacts(0.0);
      double impulse = 0.0;
      bool wall = false, floor = false;
      for (const GripperContact& c : contacts) {
        if (c.other == 0 && c.p_W.z() <= options_.floor_contact_height_m) {
          floor = true;
          continue;
        }
        impulse += std::max(0.0, c.impulse_ns);
        if (c.other == 0) wall = true;
      }
      const double force = impulse / dt_;
      if (floor && !wall && !(force > options_.push_force_limit_n)) {
        r_.contacts = std::move(contacts);
        break;  // the finger tips touched down: a normal stop
      }
      if (wall || force > options_.push_force_limit_n) {
        r_.descent_blocked = true;
        r_.contacts = std::move(contacts);
        std::ostringstream why;
        why << "the descent stopped at z = " << Mm(zk) << ", " << Mm(zk - grasp_.p_WG.z())
            << " above the reach, " << (wall ? "on the container" : "on the force guard") << " ("
            << Num(force, 3) << " N): " << DescribeContacts(r_.contacts);
        blocked_reason_ = why.str();
        break;
      }
    }
    r_.stop_z_m = z_;
    gripper.Stop();
  }

  // 3. Close until the fingers stall: slowly, so the stalled motor stays under its force cap.
  bool Close(Gripper& gripper) {
    const double min_gap = model_.MinOpening();
    gripper.DriveFingers(options_.closing_speed_mps, force_, dt_);
    const int max_close = static_cast<int>(std::ceil(options_.max_close_time_s / dt_));
    const int window = options_.stall_steps;
    std::vector<double> gaps;  // opening after each closing step
    gaps.reserve(max_close);
    for (int k = 0; k < max_close; ++k) {
      Step();
      gaps.push_back(gripper.Opening());
      if (gaps.back() <= min_gap + 1e-4) break;
      if (k >= window && gaps[k - window] - gaps[k] < options_.stall_speed_mps * window * dt_) {
        break;
      }
    }
    r_.gap_after_close_m = gripper.Opening();
    if (r_.gap_after_close_m > options_.min_finger_gap_m) return true;
    r_.gap_at_end_m = r_.gap_after_close_m;
    if (r_.descent_blocked) {
      return Finish(TrialOutcome::kCollisionOnDescent,
                    blocked_reason_ + "; the fingers then closed on nothing");
    }
    return Finish(TrialOutcome::kEmptyGrasp, "the fingers closed to " + Mm(r_.gap_after_close_m) +
                                                 " at z = " + Mm(z_) + ": nothing between them");
  }

  // Squeeze with exactly the grip force: a fast target speed makes the force cap the limit.
  void Squeeze(Gripper& gripper) {
    gripper.DriveFingers(model_.left_joint.velocity_mps, force_, dt_);
    const int squeeze = static_cast<int>(std::lround(options_.squeeze_time_s / dt_));
    for (int k = 0; k < squeeze; ++k) Step();
  }

  // With freeze_when_clear: once the gripper and the objects it touches are at least
  // clear_margin_m from every other moving object (boxes first, then the true distance of the
  // shapes), the rest of the lift and the hold concern only them, and the others are held fixed
  // too (given back with the trial's frozen objects). Returns whether it froze them.
  bool FreezeIfClear(Gripper& gripper, Freezer& freezer) {
    std::vector<const btCollisionObject*> mine;
    for (int part : {kPalmUserIndex, kLeftFingerUserIndex, kRightFingerUserIndex}) {
      mine.push_back(&gripper.collider(part));
    }
    std::set<int> carried;
    for (const GripperContact& c : gripper.SolverContacts(0.001)) {
      if (c.other >= 1 && carried.insert(c.other).second) {
        const auto it = objects_.find(c.other);
        if (it != objects_.end()) mine.push_back(it->second.body);
      }
    }
    std::vector<Box> boxes;
    for (const btCollisionObject* o : mine) {
      boxes.push_back(BoundsOf(*o));
      boxes.back().Pad(options_.clear_margin_m);
    }
    std::vector<btRigidBody*> rest;
    for (auto& [id, rec] : objects_) {
      if (carried.count(id) || rec.body->isStaticOrKinematicObject()) continue;
      const Box other = BoundsOf(*rec.body);
      for (size_t k = 0; k < mine.size(); ++k) {
        if (other.Overlaps(boxes[k]) && Within(*mine[k], *rec.body, options_.clear_margin_m)) {
          return false;
        }
      }
      rest.push_back(rec.body);
    }
    for (btRigidBody* b : rest) freezer.Freeze(b);
    r_.frozen_when_clear = static_cast<int>(rest.size());
    r_.clear_at_step = r_.steps;
    return true;
  }

  // Whether the shapes of a and b come within `distance` of each other.
  bool Within(const btCollisionObject& a, const btCollisionObject& b, double distance) {
    struct Near : btCollisionWorld::ContactResultCallback {
      bool found = false;
      btScalar addSingleResult(btManifoldPoint& cp, const btCollisionObjectWrapper*, int, int,
                               const btCollisionObjectWrapper*, int, int) override {
        if (cp.getDistance() < m_closestDistanceThreshold) found = true;
        return 0;
      }
    } near;
    near.m_closestDistanceThreshold = distance;
    near.m_collisionFilterGroup = btBroadphaseProxy::AllFilter;
    near.m_collisionFilterMask = btBroadphaseProxy::AllFilter;
    world_.contactPairTest(const_cast<btCollisionObject*>(&a), const_cast<btCollisionObject*>(&b),
                           near);
    return near.found;
  }

  // 4. Lift along a smooth profile (zero speed at both ends), then hold. freeze_when_clear is
  // checked every kClearCheckSteps steps (1/60 s at the default step; the carried object rises at
  // most 6 mm in that time, well inside the 2 cm clearance).
  static constexpr int kClearCheckSteps = 8;
  void LiftAndHold(Gripper& gripper, Freezer& freezer) {
    bool clear = !options_.freeze_when_clear;
    const int lift = std::max(1, static_cast<int>(std::lround(options_.lift_time_s / dt_)));
    for (int k = 1; k <= lift; ++k) {
      const double t = double(k) / lift;
      const double s = t * t * (3.0 - 2.0 * t);
      if (!clear && k % kClearCheckSteps == 0) clear = FreezeIfClear(gripper, freezer);
      gripper.MoveTo(PoseAt(z_ + options_.lift_height_m * s), dt_);
      Step();
    }
    const Eigen::Isometry3d top = PoseAt(z_ + options_.lift_height_m);
    const int hold = static_cast<int>(std::lround(options_.hold_time_s / dt_));
    for (int k = 0; k < hold; ++k) {
      if (!clear && k % kClearCheckSteps == 0) clear = FreezeIfClear(gripper, freezer);
      gripper.MoveTo(top, dt_);
      Step();
    }
    gripper.Stop();
  }

  // 5. Judge: raised >= success_lift_m and touching a finger, with the pads apart.
  void Judge(Gripper& gripper) {
    r_.gap_at_end_m = gripper.Opening();
    std::set<int> touching;
    for (const GripperContact& c : gripper.SolverContacts(0.001)) {
      if (c.part != kPalmUserIndex && c.other >= 1) touching.insert(c.other);
    }
    double best_rise = -1e30;
    for (const auto& [id, rec] : objects_) {
      const double rise = rec.body->getCenterOfMassPosition().z() - rec.z0;
      if (touching.count(id)) best_rise = std::max(best_rise, rise);
      if (rise >= options_.success_lift_m && touching.count(id)) r_.held_ids.push_back(id);
    }
    if (!r_.held_ids.empty() && r_.gap_at_end_m > options_.min_finger_gap_m) {
      std::ostringstream s;
      s << "lifted object" << (r_.held_ids.size() > 1 ? "s" : "");
      for (size_t i = 0; i < r_.held_ids.size(); ++i) s << (i ? ", " : " ") << r_.held_ids[i];
      s << " by " << Mm(options_.lift_height_m) << " and held it " << options_.hold_time_s
        << " s with the pads " << Mm(r_.gap_at_end_m) << " apart";
      Finish(TrialOutcome::kSuccess, s.str());
      return;
    }
    r_.held_ids.clear();
    std::string what;
    if (touching.empty()) {
      what = "the fingers closed to " + Mm(r_.gap_after_close_m) +
             " on something that was not lifted with them";
    } else {
      what = "the object between the fingers rose only " + Mm(std::max(0.0, best_rise));
    }
    if (r_.descent_blocked) {
      Finish(TrialOutcome::kCollisionOnDescent, blocked_reason_ + "; then " + what);
      return;
    }
    Finish(TrialOutcome::kSlipped, what);
  }

  btMultiBodyDynamicsWorld& world_;
  const GripperModel& model_;
  const WorldGrasp& grasp_;
  const TrialOptions& options_;
  const double dt_;
  const std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();
  double force_ = 0.0;  // the squeeze [N]
  TrialResult r_;
  std::map<int, ObjectRecord> objects_;
  double top_z_ = 0.0;
  double z_ = 0.0;  // TCP height where the descent ended (or the checked descent, before a push)
  bool push_on_ = false;
  std::string blocked_reason_;
};

}  // namespace

TrialResult RunTrial(btMultiBodyDynamicsWorld& world, const GripperModel& model,
                     const WorldGrasp& grasp, const TrialOptions& options) {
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
  return TrialRun(world, model, grasp, options).Run();
}

}  // namespace dbp::sim
