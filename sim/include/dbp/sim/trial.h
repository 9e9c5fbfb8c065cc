// One top-down grasp trial in a Bullet world: place the open gripper above everything, descend,
// close until the fingers stall, lift 20 cm, hold 0.5 s, and judge.
//
// Frames: the world W (z up, container floor at z = 0), the camera C (OpenCV) with pose X_WC, the
// gripper's TCP frame T (gripper.h: x_T closing axis, z_T approach). A top-down grasp has
// z_T = -z_W. Units: metres, radians, seconds, newtons.
//
// The trial works on any btMultiBodyDynamicsWorld (a dbp::sim::World's, or a GraspBench's) whose
// collision objects follow the user-index convention of world.h: 0 = container, table or floor,
// 1 + i = object i (a btRigidBody), negative = gripper parts. It leaves the objects where the
// trial put them (a held object hangs where the gripper was) and removes the gripper again.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "dbp/planner.h"
#include "dbp/sim/gripper.h"

class btMultiBodyDynamicsWorld;
class btRigidBody;

namespace dbp::sim {

/// A top-down grasp in the world frame.
struct WorldGrasp {
  /// Where the TCP (midway between the finger tips) ends the descent [m]: the grasp centre at
  /// reach depth. p_WG.z() is the reach: the finger tips go down to it.
  Eigen::Vector3d p_WG = Eigen::Vector3d::Zero();
  /// Direction of the closing axis in the horizontal plane [rad], from +x_W towards +y_W. Any
  /// finite value (the gripper is symmetric, so yaw and yaw + pi are the same grasp).
  double yaw_rad = 0.0;
  /// Opening of the pads before the descent [m], > 0. Wider than the gripper's stroke is
  /// out_of_reach.
  double width_m = 0.0;
};

/// The TCP pose of a top-down grasp: origin p_WG, x_T = (cos yaw, sin yaw, 0), z_T = -z_W.
Eigen::Isometry3d TopDownPose(const Eigen::Vector3d& p_WT, double yaw_rad);

/// Converts a planner grasp (camera frame C: p_CG, R_CG with x_G the closing axis) to the world
/// with the camera pose X_WC. The approach is taken vertical (a top-down grasp) whatever the
/// camera's tilt; the yaw is that of the closing axis projected on the horizontal plane. Throws
/// std::invalid_argument if the grasp is not finite, its width is not > 0, or its closing axis is
/// within 10 degrees of vertical (no top-down grasp closes along it).
WorldGrasp ToWorldGrasp(const Grasp& grasp, const Eigen::Isometry3d& X_WC);

enum class TrialOutcome {
  kSuccess,             ///< an object was lifted >= success_lift_m between the fingers
  kCollisionOnDescent,  ///< the descent hit an object or a wall (aborted, or the grasp then failed)
  kEmptyGrasp,          ///< the fingers closed on nothing
  kSlipped,             ///< the fingers closed on something that was not lifted or fell out
  kOutOfReach,          ///< wider than the stroke, or the grasp centre outside the container
  kInitialCollision,    ///< the open gripper at its start pose already touched something
};
/// "success", "collision_on_descent", "empty_grasp", "slipped", "out_of_reach",
/// "initial_collision".
const char* ToString(TrialOutcome outcome);
/// Parses the names above; throws std::invalid_argument naming `field` and the text otherwise.
TrialOutcome ParseTrialOutcome(const std::string& text, const std::string& field = "outcome");

/// What the descent does when a gripper part touches something.
enum class DescentContactPolicy {
  kStop,   ///< stop at the last step without contact, record the contact, and close there
  kAbort,  ///< end the trial with collision_on_descent (floor touches excepted, see below)
  /// A position-controlled descent with a force guard, like a robot arm moving to the planned
  /// pose: from the first contact on, the gripper moves on at descent_speed_mps with the physics
  /// stepped, pushing what it touches; it stops (and closes there) when the gripper's contact
  /// force exceeds push_force_limit_n or a part touches the container above the floor.
  kPush,
};

/// "stop", "abort", "push".
const char* ToString(DescentContactPolicy policy);
/// Parses the names above; throws std::invalid_argument naming `field` and the text otherwise.
DescentContactPolicy ParseDescentContactPolicy(const std::string& text,
                                               const std::string& field = "descent");

/// Trial parameters. Defaults: the procedure of the issue (2 mm steps, lift 20 cm, hold 0.5 s,
/// success at 10 cm) and our measured set-up (SIM-NOTES).
struct TrialOptions {
  /// Physics step [s], in [1e-4, 0.02]. Default 1/480 s, half the World's settling step: at
  /// 1/240 s the 60 N squeeze drove each pad 1.5 mm into a 26 mm wood block and squeezed a 13 g
  /// cup and a 6 g sponge out of the grip; at 1/480 s (and 1/1000 s) all three are held, the pads
  /// within 0.6 mm of the surface (docs/sim.md, "Trial time step").
  double time_step_s = 1.0 / 480.0;
  /// Descent step [m], in (0, 0.002]. Default 0.002 m: a contact is caught within 2 mm.
  double descent_step_m = 0.002;
  /// The finger tips start this far above the highest point of every object and the container
  /// [m], in [0.001, 1]. Default 0.03 m.
  double start_clearance_m = 0.03;
  /// If set, the TCP starts at this height [m] instead (e.g. a fixed robot approach height); the
  /// open gripper can then already touch a tall pile (initial_collision). Finite.
  std::optional<double> start_height_m;
  /// What a contact during the descent does. Default kStop (a force-guarded move stops on
  /// contact); the failure of a grasp that stopped on an object or a wall is reported as
  /// collision_on_descent.
  DescentContactPolicy on_descent_contact = DescentContactPolicy::kPush;
  /// kPush: the descent speed after the first contact [m/s], in (0, 1]. Default 0.1 m/s, a
  /// moderate approach speed of a UR5-class arm.
  double descent_speed_mps = 0.1;
  /// kPush: the force guard [N], in (0, 1e4]: the summed normal force of every gripper contact
  /// in one step above this stops the descent. Default 20 N: well above what pushing a catalogue
  /// object aside takes (its weight times friction, under 6 N for the heaviest), well below a
  /// UR5's protective stop.
  double push_force_limit_n = 20.0;
  /// Contacts with the container/table (user index 0) whose point lies below this height [m] are
  /// the floor: the finger tips touching down is a normal stop (not a collision), in [0, 0.05].
  /// Default 0.005 m.
  double floor_contact_height_m = 0.005;
  /// Closing speed of each finger [m/s], in (0, the URDF velocity limit]. Default 0.05 m/s: slow
  /// enough that the stalled motor stays below its force cap (SIM-NOTES), within the 2F-85's
  /// 20-150 mm/s.
  double closing_speed_mps = 0.05;
  /// Squeezing force of the fingers [N], in (0, the URDF effort]. 0 = the URDF effort. Default 0.
  double grip_force_n = 0.0;
  /// The fingers have stalled when their mean closing speed over the last stall_steps steps is
  /// below this [m/s] (a mean, so that contact jitter does not hide a stall), in (0, 0.05].
  /// Default 0.002 m/s (0.1 mm in 50 ms).
  double stall_speed_mps = 0.002;
  /// Window of the stall criterion [steps], in [1, 1000]. Default 12 (50 ms).
  int stall_steps = 12;
  /// Give up closing after this long [s], in (0, 10]. Default 2 s (the full stroke takes 0.85 s
  /// at the default speed).
  double max_close_time_s = 2.0;
  /// After the stall, squeeze with the full grip force for this long before lifting [s], in
  /// [0, 2]. Default 0.1 s.
  double squeeze_time_s = 0.1;
  /// Lift height [m], in (0, 2]. Default 0.20 m (the 20 cm).
  double lift_height_m = 0.20;
  /// Duration of the lift [s], in (0, 20]: a smooth (zero speed at both ends) profile. Default
  /// 0.8 s (0.25 m/s on average).
  double lift_time_s = 0.8;
  /// Hold after the lift [s], in [0, 20]. Default 0.5 s.
  double hold_time_s = 0.5;
  /// An object counts as held when it rose at least this much [m] and touches a finger, in
  /// (0, lift_height_m]. Default 0.10 m (the 10 cm).
  double success_lift_m = 0.10;
  /// A held object needs the pads at least this far apart at the end [m], in [0, 0.05].
  /// Default 0.003 m: closer means the fingers closed on nothing (or on a sliver).
  double min_finger_gap_m = 0.003;
  /// If set, grasp centres outside this horizontal box [m] are out_of_reach (the container's
  /// interior; a dbp::sim::World's ContainerInterior()).
  std::optional<Eigen::AlignedBox2d> reach_xy_m;
  /// Objects whose bounds come within this of the gripper's path (its bounds where the descent
  /// ended, extended up by the lift) take part in the trial's physics [m], in [0, 1]. Default
  /// 0.03 m (the fingers and the palm move inside the path, so everything they touch is
  /// awake); at 0.05 m a cosmetics trial also woke the second ring of 40 mm bottles (38 of 60
  /// awake instead of 18, the trial 1.8 times slower), with the grasp outcomes within their
  /// intervals either way (docs/results.md, "The trial's awake margin: what it changed").
  double dynamic_margin_m = 0.03;
  /// Hold every other object fixed during the trial (made static, then given back unchanged with
  /// its velocity): in a settled pile they would barely move in the trial's 1-2 s, and leaving
  /// them out of the solver makes a trial in the 45-object bin 2-3 times faster (measured: about
  /// 0.3 instead of 0.75-1 ms a step). The approximation: an object lifted out from under a
  /// frozen one meets a fixed obstacle. Default true.
  bool freeze_distant_objects = true;
  /// During the lift and the hold, as soon as the gripper and the objects it touches are at least
  /// clear_margin_m from every other moving object (checked every 8 steps: bounding boxes first,
  /// then the distance between the shapes), hold every other object fixed too (given back with
  /// the others after the trial): from there on the trial concerns only the gripper and what it
  /// carries. The approximation: a neighbour still moving stops for the rest of the trial and
  /// goes on in the settle after it, and a carried object that falls lands on a fixed pile.
  /// Default true (docs/sim.md, "Freezing once clear").
  bool freeze_when_clear = true;
  /// The clearance of freeze_when_clear [m], in [0, 1]. Default 0.02 m: ten times the descent's
  /// 2 mm contact step, and more than the 6 mm the carried object rises between two checks at
  /// the lift's top speed.
  double clear_margin_m = 0.02;
  /// Bullet parameters of the gripper.
  GripperPhysicsOptions gripper;

  /// Throws std::invalid_argument naming the field ("trial.<field>") and the bad value.
  void Validate() const;
};

/// Everything a trial did.
struct TrialResult {
  TrialOutcome outcome = TrialOutcome::kEmptyGrasp;
  /// One sentence with the reason (always set, also for success).
  std::string reason;
  /// Ids of the held objects at the end (1 + i), ascending. Non-empty iff success.
  std::vector<int> held_ids;
  /// The contacts that stopped the descent or made it fail (empty if the descent reached the
  /// target untouched, or the start was clear).
  std::vector<GripperContact> contacts;
  /// The descent stopped on something other than the floor.
  bool descent_blocked = false;
  double start_z_m = 0.0;   ///< TCP height at the start [m]
  double target_z_m = 0.0;  ///< the grasp's reach, p_WG.z() [m]
  double stop_z_m = 0.0;    ///< TCP height where the descent ended [m]
  double gap_after_close_m = 0.0;  ///< pad gap when the fingers stalled [m]
  double gap_at_end_m = 0.0;       ///< pad gap after the hold [m]
  int descent_checks = 0;   ///< contact checks during the descent
  int steps = 0;            ///< physics steps taken (closing, squeeze, lift, hold)
  int frozen_objects = 0;   ///< objects held fixed during the trial (freeze_distant_objects)
  /// Objects held fixed once the gripper was clear of them (freeze_when_clear), and the step
  /// (of `steps`) when that happened, -1 if it never did.
  int frozen_when_clear = 0;
  int clear_at_step = -1;
  double wall_time_ms = 0.0;  ///< wall-clock time of the trial [ms] (not deterministic)
};

/// Runs one trial in `world`. The gripper model's URDF limits and `options` apply; the world's
/// gravity, solver and objects are used as they are. Throws std::invalid_argument for invalid
/// options or a non-finite grasp (bad input never becomes an outcome). Deterministic: the same
/// world state and grasp give the same result (apart from wall_time_ms).
TrialResult RunTrial(btMultiBodyDynamicsWorld& world, const GripperModel& gripper,
                     const WorldGrasp& grasp, const TrialOptions& options = TrialOptions());

/// A minimal dynamics world for grasp experiments without a scenario: a static floor slab (top at
/// z = 0, user index 0) and the boxes, cylinders and spheres the caller adds (user index 1 + i).
/// Same set-up as World: btMultiBodyDynamicsWorld, btMultiBodyConstraintSolver, 50 iterations,
/// gravity -9.81 m/s^2, 1 mm margins, steps of 1/240 s. Not copyable.
class GraspBench {
 public:
  /// `floor_half_size_m`: half the side of the square floor [m], in (0, 100].
  explicit GraspBench(double floor_half_size_m = 1.0);
  ~GraspBench();
  GraspBench(const GraspBench&) = delete;
  GraspBench& operator=(const GraspBench&) = delete;

  /// Adds a box of full sides `size_m` at pose X_WO (centre); returns its id (1 + index).
  /// Throws std::invalid_argument for non-positive sizes or mass, or friction outside [0, 10].
  int AddBox(const Eigen::Vector3d& size_m, const Eigen::Isometry3d& X_WO, double mass_kg,
             double friction = 0.6);
  /// Adds a cylinder (axis along the pose's z) of `diameter_m` and `length_m`.
  int AddCylinder(double diameter_m, double length_m, const Eigen::Isometry3d& X_WO,
                  double mass_kg, double friction = 0.6);
  /// Adds a sphere of `diameter_m`.
  int AddSphere(double diameter_m, const Eigen::Isometry3d& X_WO, double mass_kg,
                double friction = 0.6);

  /// Steps until every object is slower than 5 mm/s and 0.05 rad/s for 12 steps, or max_steps.
  /// Returns the steps taken.
  int Settle(int max_steps = 2400);
  /// Advances `steps` fixed steps.
  void Step(int steps = 1);

  btMultiBodyDynamicsWorld& world();
  int object_count() const;
  /// Pose of object `id`'s centre; throws std::invalid_argument for a bad id.
  Eigen::Isometry3d ObjectPose(int id) const;
  btRigidBody& object_body(int id);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace dbp::sim
