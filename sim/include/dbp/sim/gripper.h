// The two-finger parallel gripper of the validation world: its model read from a URDF, and its
// Bullet multibody (a kinematic palm with two force-limited prismatic fingers).
//
// Frames (robots/README.md has the numbers):
//   P  the palm link's frame in the URDF (root link).
//   T  the tool centre point: the URDF link `tcp` (fixed to the palm), midway between the finger
//      tips. x_T is the closing axis (the actuated finger moves along +x_T when closing), z_T the
//      approach direction (from the palm towards the finger tips). A grasp frame G of the planner
//      (x_G = closing axis, z_G = approach) is placed at T.
// Units: metres, kilograms, newtons, seconds.
//
// The dimensions live only in the URDF: the Bullet bodies are built from its collision boxes, its
// joint limits and its inertials, so there is no second copy of them in C++.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <Eigen/Geometry>

class btMultiBody;
class btMultiBodyDynamicsWorld;
class btCollisionObject;

namespace dbp::sim {

/// Collision-object user indices of the gripper parts (World's convention: 0 = container, table or
/// floor; 1 + i = object i; negative = gripper).
constexpr int kPalmUserIndex = -1;
constexpr int kLeftFingerUserIndex = -2;
constexpr int kRightFingerUserIndex = -3;

/// One collision box of a link, in that link's URDF frame.
struct GripperBox {
  Eigen::Isometry3d X_LB = Eigen::Isometry3d::Identity();  ///< box centre and axes in the link frame
  Eigen::Vector3d size_m = Eigen::Vector3d::Zero();         ///< full side lengths [m], all > 0
};

/// One rigid link of the gripper as the URDF gives it.
struct GripperLink {
  std::string name;
  double mass_kg = 0.0;                                  ///< > 0
  Eigen::Vector3d p_LCom = Eigen::Vector3d::Zero();      ///< centre of mass in the link frame [m]
  Eigen::Vector3d inertia_kgm2 = Eigen::Vector3d::Zero();  ///< principal moments about the COM
  std::vector<GripperBox> boxes;                         ///< at least one
};

/// A prismatic finger joint: the child link frame is X_PJ translated by q * axis_J.
struct FingerJoint {
  std::string name;
  Eigen::Isometry3d X_PJ = Eigen::Isometry3d::Identity();  ///< joint frame in the palm frame
  Eigen::Vector3d axis_J = Eigen::Vector3d::UnitX();        ///< unit axis in the joint frame
  double lower_m = 0.0;       ///< joint limit: fully open [m]
  double upper_m = 0.0;       ///< joint limit: fully closed [m], > lower_m
  double effort_n = 0.0;      ///< force limit of the finger motor [N], > 0
  double velocity_mps = 0.0;  ///< speed limit [m/s], > 0
};

/// The immutable gripper model. Build it with LoadGripperUrdf or ParseGripperUrdf.
///
/// The URDF subset it accepts: a root link (the palm) with box collisions; exactly two prismatic
/// joints from the palm to two finger links with box collisions, one of them mimicking the other
/// (`<mimic joint=... multiplier=m offset=0>`, m > 0); a fixed joint from the palm to the TCP link
/// (no geometry needed), whose x axis is the closing direction of the actuated finger and whose z
/// axis is perpendicular to it. Inertials must have zero rpy and zero products of inertia;
/// collisions must be boxes. Anything else is rejected with a message that names the element.
struct GripperModel {
  std::string source;       ///< file or label the model came from (for messages)
  GripperLink palm;
  GripperLink left;         ///< the finger of the actuated joint
  GripperLink right;        ///< the finger of the mimic joint
  FingerJoint left_joint;   ///< actuated
  FingerJoint right_joint;  ///< q_right = mimic_multiplier * q_left
  double mimic_multiplier = 1.0;
  Eigen::Isometry3d X_PT = Eigen::Isometry3d::Identity();  ///< TCP frame in the palm frame

  /// Inner gap between the finger pads [m] along x_T with the actuated joint at q_left [m]
  /// (pads facing each other: the smallest distance between the two fingers' boxes along the
  /// closing axis). Linear in q_left.
  double OpeningAt(double q_left_m) const;
  /// The largest opening [m] (both joints at their open limit): the stroke.
  double MaxOpening() const { return OpeningAt(left_joint.lower_m); }
  /// The opening with the fingers fully closed [m] (0 when the pads meet).
  double MinOpening() const { return OpeningAt(left_joint.upper_m); }
  /// The actuated joint position [m] that gives `opening_m`. Throws std::invalid_argument naming
  /// "opening_m" and its value unless MinOpening() <= opening_m <= MaxOpening().
  double JointForOpening(double opening_m) const;
  /// Length of the fingers below the palm along z_T [m]: from the lowest palm box face to the
  /// finger tips.
  double FingerLengthBelowPalm() const;
  /// Lowest point of the finger tips along z_T, measured from the TCP [m] (0 when the TCP sits
  /// exactly at the tips, as in robots/dbp_2f85.urdf).
  double FingerTipOffsetFromTcp() const;
};

/// One collision box of the gripper, posed in the world.
struct PosedGripperBox {
  int part = 0;  ///< kPalmUserIndex, kLeftFingerUserIndex or kRightFingerUserIndex
  Eigen::Isometry3d X_WB = Eigen::Isometry3d::Identity();  ///< box centre and axes in the world
  Eigen::Vector3d size_m = Eigen::Vector3d::Zero();         ///< full side lengths [m]
};

/// Every collision box of the gripper with its TCP at X_WT and the pads `opening_m` apart, by the
/// URDF's kinematics (the same boxes and poses the Gripper's Bullet bodies get): the palm's boxes,
/// then the left finger's, then the right finger's. Throws std::invalid_argument for an opening
/// outside the model's range (JointForOpening) or a non-finite pose.
std::vector<PosedGripperBox> GripperBoxesAt(const GripperModel& model,
                                            const Eigen::Isometry3d& X_WT, double opening_m);

/// Path of the bundled gripper, robots/dbp_2f85.urdf.
std::string DefaultGripperUrdfPath();

/// Reads and checks a gripper URDF. Throws std::invalid_argument naming the file and the element
/// (link, joint, attribute) and its bad value; unreadable files also throw std::invalid_argument.
GripperModel LoadGripperUrdf(const std::string& path);
/// Same from URDF XML text; `source` names it in messages.
GripperModel ParseGripperUrdf(const std::string& xml, const std::string& source);

/// Physical parameters of the gripper's Bullet bodies that a URDF does not carry.
struct GripperPhysicsOptions {
  /// Collision margin of every gripper box [m], in [0, 0.005]. Default 0.001 m: SIM-NOTES (the
  /// default 0.04 m would swallow an 8-10 mm finger).
  double margin_m = 0.001;
  /// Friction coefficient of the finger pads, in [0, 5]. Default 1.0: rubber-like pads (our
  /// choice; the 2F-85's silicone pads grip at least this well).
  double finger_friction = 1.0;
  /// Friction coefficient of the palm, in [0, 5]. Default 0.5 (aluminium-like, our choice).
  double palm_friction = 0.5;
  /// Error reduction of the mimic coupling (btMultiBodyGearConstraint), in (0, 1]. Default 0.2:
  /// non-zero as SIM-NOTES requires (Bullet's default 0 lets the fingers drift apart).
  double mimic_erp = 0.2;

  /// Throws std::invalid_argument naming the field and its value.
  void Validate() const;
};

/// A contact (or near contact) between one gripper part and something else.
struct GripperContact {
  int part = 0;      ///< kPalmUserIndex, kLeftFingerUserIndex or kRightFingerUserIndex
  int other = 0;     ///< the other collision object's user index (0 = container/table, 1 + i)
  double distance_m = 0.0;  ///< signed distance between the two margins [m], < 0 = penetration
  Eigen::Vector3d p_W = Eigen::Vector3d::Zero();  ///< midpoint of the contact points, world [m]
  /// Normal impulse the solver applied at this point in its last step [N s] (SolverContacts
  /// only; 0 from Contacts). Divided by the step, the contact force.
  double impulse_ns = 0.0;
};

/// The gripper's Bullet bodies in one dynamics world: a btMultiBody whose base is the palm
/// (kinematic: it follows SetPose/MoveTo and is never pushed) and whose two links are the
/// prismatic fingers, coupled like the URDF mimic joint by a gear constraint, each with its joint
/// limits, and the actuated one driven by a force-limited velocity motor. Colliders carry the user
/// indices above. Constructing adds everything to the world; destroying removes it again.
/// The world must be a btMultiBodyDynamicsWorld with a btMultiBodyConstraintSolver; it must
/// outlive the gripper. Not copyable.
class Gripper {
 public:
  /// Adds the gripper with its TCP at X_WT and the pads `opening_m` apart (checked against the
  /// model's range, std::invalid_argument otherwise). Throws std::invalid_argument for invalid
  /// physics options.
  Gripper(btMultiBodyDynamicsWorld& world, const GripperModel& model, const Eigen::Isometry3d& X_WT,
          double opening_m, const GripperPhysicsOptions& options = GripperPhysicsOptions());
  ~Gripper();
  Gripper(const Gripper&) = delete;
  Gripper& operator=(const Gripper&) = delete;

  /// Teleports the palm so that the TCP is at X_WT, with zero palm velocity, and updates the
  /// colliders (no physics step).
  void SetPose(const Eigen::Isometry3d& X_WT);
  /// Moves the palm for the next physics step of `dt_s`: places it at X_WT and gives it the
  /// velocity that carries it from its current pose to X_WT in dt_s (a kinematic body must carry
  /// its velocity, or the contact solver sees it as standing still).
  void MoveTo(const Eigen::Isometry3d& X_WT, double dt_s);
  /// Makes the palm stand still at its current pose (zero velocity).
  void Stop();
  /// TCP pose in the world.
  Eigen::Isometry3d Pose() const;

  /// Sets both finger joints directly so that the pads are `opening_m` apart (zero joint speed)
  /// and updates the colliders. Throws std::invalid_argument outside the model's range.
  void SetOpening(double opening_m);
  /// The current inner gap between the pads [m].
  double Opening() const;
  /// Closing speed of the actuated finger [m/s] (> 0 while closing).
  double ClosingSpeed() const;
  /// Drives the actuated finger with a velocity motor: target closing speed `speed_mps` (< 0
  /// opens) with at most `max_force_n` [N] (impulse cap max_force_n * dt_s per step of dt_s).
  /// Throws std::invalid_argument unless max_force_n is in [0, the URDF effort] and dt_s > 0.
  void DriveFingers(double speed_mps, double max_force_n, double dt_s);

  /// Every contact of the palm and fingers with non-gripper collision objects: pairs whose margins
  /// touch or overlap (signed distance <= 0), or, with `tolerance_m` > 0, come within that of each
  /// other, from a fresh narrow-phase query at the current poses (no physics step needed).
  /// tolerance_m is in [0, 0.005]; near misses are only found as far as Bullet's narrow phase
  /// reports them (box-box pairs: only when touching). The gripper's colliders never sleep, so
  /// sleeping objects are found too. Sorted by part (palm, left, right), then other, then
  /// distance.
  std::vector<GripperContact> Contacts(double tolerance_m = 0.0) const;
  /// The contacts the physics used in its last step: points of the dispatcher's persistent
  /// manifolds between a gripper part and a non-gripper object with signed distance <= tolerance_m
  /// (in [0, 0.005]). This is what holds an object during a lift. Same order as Contacts().
  std::vector<GripperContact> SolverContacts(double tolerance_m = 0.0) const;

  btMultiBody& multibody();
  const GripperModel& model() const;
  /// The collider of a part (kPalmUserIndex, kLeftFingerUserIndex or kRightFingerUserIndex).
  const btCollisionObject& collider(int part) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace dbp::sim
