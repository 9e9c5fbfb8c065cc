// The validation world: an immutable scene description (Scene) and the mutable physics state
// (World) built from it.
//
// Conventions (shared by every file of dbp::sim):
// - World frame W: z up, the container floor (or table top) at z = 0, the container centred on the
//   origin with its long side along x. Units metres, kilograms, seconds, radians.
// - Physics: Bullet in double precision, a btMultiBodyDynamicsWorld with a
//   btMultiBodyConstraintSolver, fixed steps of 1/240 s, 50 solver iterations, gravity -9.81 m/s^2
//   along z, collision margins 1 mm on boxes, cylinders and hulls (hull points are shrunk by the
//   margin first, so the surface stays where the catalogue puts it).
// - Every collision object's getUserIndex() tells what it is: 0 = container, table or ground;
//   1 + i = object i of the scene (the id the camera writes into its id image); -1 = gripper palm,
//   -2 = left finger, -3 = right finger (the gripper is added by gripper.h, not by World).
// - Object i of the scene has id 1 + i for the whole life of the World; removing it (it left the
//   container, or it was grasped) takes it out of the dynamics world but keeps its id.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "dbp/sim/camera.h"
#include "dbp/sim/catalogue.h"

class btMultiBodyDynamicsWorld;
class btRigidBody;

namespace dbp::sim {

/// The container the objects are dropped into. Its floor's top face is at z = 0 and its interior
/// is centred on the origin, the long side along x.
struct ContainerSpec {
  enum class Kind {
    kBox,    ///< an open box: a floor plate and four walls around the interior
    kTable,  ///< a flat table top; the interior is a marked area on it (no walls)
  };
  Kind kind = Kind::kBox;
  /// Interior size [m]: x (long side), y, and wall height z (ignored for a table; use 0). Every
  /// used entry finite and in (0, 5]. Default 480 x 390 x 250 mm: the paper's bin (Sec. 3).
  Eigen::Vector3d inner_size_m{0.48, 0.39, 0.25};
  /// Wall thickness [m], in [0.001, 0.1]. Default 10 mm (a plastic tote).
  double wall_thickness_m = 0.01;
  /// Floor plate (or table top) thickness [m], in [0.001, 0.1]. Default 10 mm.
  double floor_thickness_m = 0.01;
  /// Size of the ground plate under a box, or of the whole table top, along x and y [m]; must be at
  /// least the container's outer size, at most 20 m. 0 (either entry) = no ground under a box
  /// (a table always has a top). Default 1.2 x 1.0 m.
  Eigen::Vector2d ground_size_m{1.2, 1.0};
  /// Friction coefficient of floor, walls and ground, in [0, 10]. Default 0.5.
  double friction = 0.5;

  /// Throws std::invalid_argument naming the field ("container.<field>") and the bad value.
  void Validate() const;
  /// The interior as a world-frame box: x in +-inner_x/2, y in +-inner_y/2, z in [0, wall height]
  /// (a table: z in [0, 0]).
  Eigen::AlignedBox3d Interior() const;
};
const char* ToString(ContainerSpec::Kind kind);

/// The boxes the container is built of (floor plate, walls, ground plate or table top), as box
/// parts posed in the world frame (X_OP = X_WP). Validates the spec.
std::vector<ShapePart> ContainerParts(const ContainerSpec& container);

/// Physics parameters. The defaults are the set-up that held 20/20 grasps in seeded trials.
struct PhysicsOptions {
  /// Fixed step [s], in [1e-4, 0.02]. Default 1/240 s.
  double time_step_s = 1.0 / 240.0;
  /// Constraint solver iterations, in [1, 1000]. Default 50 (with 5, a lying can was lifted 0/10).
  int solver_iterations = 50;
  /// Gravity along z [m/s^2], finite, <= 0. Default -9.81.
  double gravity_z_mps2 = -9.81;
  /// Collision margin of boxes, cylinders and hulls [m], in [0, 0.01]. Default 1 mm: Bullet's
  /// default 4 cm would swallow thin walls.
  double margin_m = 0.001;
  /// Skip a convex pair's GJK while the axis that last showed it apart still shows it farther
  /// apart than a contact can be (docs/sim.md, "The separation cache"). The contacts are the same
  /// to the bit either way; off only to measure it. Default true.
  bool separation_cache = true;

  /// Throws std::invalid_argument naming the field ("physics.<field>") and the bad value.
  void Validate() const;
};

/// When a scene counts as settled, and what counts as having left the container.
struct SettleOptions {
  /// What "still" means (docs/sim.md, "Settling").
  enum class Criterion {
    /// Every present object stays within max_linear_speed_mps x the window of the position of its
    /// centre of mass, and within max_angular_speed_radps x the window of its orientation, where
    /// both were when the window began, for a window of quiet_steps steps: its mean speed over
    /// the window is below the limits. Any object outside starts a new window for all. The
    /// default: a pile at rest in Bullet keeps single objects jittering (bin-45 seed 3: one to
    /// six objects at a time at 1-4 cm/s or 0.3-1.6 rad/s, a different one each time), which kept
    /// the speed criterion running to its 10 s time-out.
    kMotion,
    /// Every present object's instantaneous linear and angular speed below the limits at each of
    /// quiet_steps consecutive steps (the criterion before kMotion).
    kSpeed,
  };
  Criterion criterion = Criterion::kMotion;
  /// The linear speed limit [m/s], in (0, 1]. Default 0.01: between the loose (0.02) and strict
  /// (0.005) criteria measured on a 40-object bin; a depth camera at 0.85 m sees 1.4 mm pixels, so
  /// 1 cm/s is under a pixel in 0.15 s. With kMotion and 12 steps: 0.5 mm in 50 ms.
  double max_linear_speed_mps = 0.01;
  /// The angular speed limit [rad/s], in (0, 10]. Default 0.3 (the loose criterion): balls
  /// spinning in place at 0.1-0.4 rad/s kept bin-45 from settling for seconds with 0.1, while
  /// their surfaces moved under 1.5 cm/s. With kMotion and 12 steps: 0.86 degrees in 50 ms.
  double max_angular_speed_radps = 0.3;
  /// The window [steps], in [1, 10000]. Default 12 (50 ms): a body at the top of a bounce is
  /// momentarily slow (and falls 3 mm in the 25 ms either side of it).
  int quiet_steps = 12;
  /// Give up after this much simulated time [s], in (0, 600]. Default 10 s.
  double timeout_s = 10.0;
  /// An object whose centre of mass leaves the interior's footprint grown by this [m], or drops
  /// more than this below the floor, has left the container and is removed. In [0, 1].
  /// Default 0.0: an object balanced on a wall's top is out.
  double escape_margin_m = 0.0;
  /// Bullet's linear and angular velocity damping (the fraction of speed lost per second) given to
  /// every object while settling (Populate and Settle) and taken off again afterwards: rigid balls
  /// and cans otherwise roll around a pile for seconds. In [0, 1]. Defaults 0.05 and 0.5: on
  /// bin-45 (8 seeds) the mean settle went from 1100 to 760 steps and the worst from 2850 (timed
  /// out) to 880; contacts and friction are unchanged.
  double linear_damping = 0.05;
  double angular_damping = 0.5;

  /// Throws std::invalid_argument naming the field ("settle.<field>") and the bad value.
  void Validate() const;
};

/// How Populate drops the scene's objects.
struct DropOptions {
  enum class Mode {
    kPile,   ///< random orientations, dropped in batches from above the rim (a bin)
    kLayer,  ///< one layer: a stable resting orientation (on a flat face, centre of mass above
             ///< it), random yaw, placed side by side just above the floor with footprints 5 mm
             ///< apart where possible, on top of the others otherwise (the paper's 2D clutter)
  };
  Mode mode = Mode::kPile;
  /// Objects released together, in [1, 10000]. Default 8.
  int batch_size = 8;
  /// Pile: the lowest point of a batch starts this far above the rim (or the highest object of the
  /// pile so far, if higher) [m], in [0, 2]. Layer: above the floor. Default 0.02.
  double drop_gap_m = 0.02;
  /// Steps simulated after each batch before the next is released, in [0, 100000]. Default 90
  /// (0.375 s: a fall of 30 cm takes 0.25 s).
  int steps_between_batches = 90;
  /// Objects are released this far inside the walls [m], in [0, 1]. Default 0.01.
  double wall_clearance_m = 0.01;
  /// Layer: each object takes one of its stable rests (at random) whose centre of mass lies at
  /// most this fraction higher above the floor than in its lowest rest, in [0, 100]. Default 0.1:
  /// objects lie as a hand puts them down in one layer (the paper's Fig. 8b: the chips can and
  /// the screwdriver on their sides, the sponge flat; a cup may stand or lie). A large value (100)
  /// takes any stable rest, the scenes before this option (a 250 mm can standing on end).
  double rest_height_tolerance = 0.1;

  /// Throws std::invalid_argument naming the field ("drop.<field>") and the bad value.
  void Validate() const;
};
const char* ToString(DropOptions::Mode mode);
const char* ToString(SettleOptions::Criterion criterion);

/// The immutable description of a scene: everything needed to build a World.
struct Scene {
  /// Name for messages and outputs, e.g. "bin-45".
  std::string name = "scene";
  ContainerSpec container;
  /// The objects; object i has id 1 + i. May be empty (an empty container). Each is validated.
  std::vector<ObjectType> objects;
  CameraSpec camera;
  /// URDF of the gripper for grasp trials; empty = the default gripper in robots/ (gripper.h).
  std::string gripper_urdf;
  PhysicsOptions physics;
  SettleOptions settle;
  DropOptions drop;

  /// Validates every part; throws std::invalid_argument naming the field and the bad value.
  void Validate() const;
};

/// What a settle did.
struct SettleReport {
  bool settled = false;           ///< false = timed out
  int steps = 0;                  ///< physics steps taken
  double sim_time_s = 0.0;        ///< steps x time step [s]
  double wall_time_s = 0.0;       ///< wall-clock time [s]
  std::vector<int> removed_ids;   ///< objects removed because they left the container
  double max_linear_speed_mps = 0.0;    ///< the fastest present object at the end [m/s]
  double max_angular_speed_radps = 0.0; ///< the fastest-turning present object at the end [rad/s]
  /// When timed out: the objects still moving, by id (kMotion: those outside their window's
  /// bounds when the last window was started; kSpeed: those at or above either speed limit).
  std::vector<int> moving_ids;
};

/// What Populate did: the drops, then the final settle.
struct PopulateReport {
  int dropped = 0;                ///< objects released
  int drop_steps = 0;             ///< steps simulated between batches
  SettleReport settle;            ///< the final settle (removed_ids include those during drops)
  double wall_time_s = 0.0;       ///< the whole populate [s]
};

/// The state of one object.
struct ObjectState {
  bool present = false;
  Eigen::Isometry3d X_WO = Eigen::Isometry3d::Identity();  ///< pose of the object frame
  Eigen::Vector3d v_WB = Eigen::Vector3d::Zero();  ///< linear velocity of the centre of mass [m/s]
  Eigen::Vector3d w_WB = Eigen::Vector3d::Zero();  ///< angular velocity [rad/s]
};

/// Poses and velocities of every object (index i = object id 1 + i).
struct WorldSnapshot {
  std::vector<ObjectState> objects;
};

/// The mutable physics state of a Scene. Not copyable, not thread-safe.
///
/// Determinism: with the same Scene and seed, Populate and Settle give bit-identical poses, within
/// a process and across processes. A rebuilt dynamics world (Restore, Rebuild) starts without
/// contact caches; trials that must not depend on what was simulated before call Rebuild first
/// ("a fresh world, solver and broadphase per trial").
class World {
 public:
  /// Builds the container; no object is present yet. Throws std::invalid_argument if the scene is
  /// invalid.
  explicit World(Scene scene);
  ~World();
  World(const World&) = delete;
  World& operator=(const World&) = delete;

  const Scene& scene() const;
  const ContainerSpec& container() const;
  /// The interior as a world-frame box (see ContainerSpec::Interior).
  Eigen::AlignedBox3d ContainerInterior() const;

  /// Drops every scene object that is not yet present (all of them in a fresh World) as
  /// DropOptions say, with random poses from `seed`, then settles. Objects that leave the container
  /// are removed and reported.
  PopulateReport Populate(uint64_t seed);
  /// Steps until settled or timed out, removing objects that leave the container.
  SettleReport Settle();
  SettleReport Settle(const SettleOptions& options);
  /// Advances `steps` fixed steps (no removal of escaped objects). steps >= 0.
  void Step(int steps = 1);
  /// Removes every present object that has left the container; returns their ids.
  std::vector<int> RemoveEscaped();

  /// The dynamics world, for adding a gripper and stepping it. Bodies added by the caller must be
  /// removed again before Restore, Rebuild or the World's destruction.
  btMultiBodyDynamicsWorld& dynamics_world();
  const btMultiBodyDynamicsWorld& dynamics_world() const;

  /// Number of scene objects (ids 1 .. object_count()), present or not.
  int object_count() const;
  /// Whether object `id` is in the dynamics world. Throws std::invalid_argument for an id outside
  /// 1 .. object_count().
  bool IsPresent(int id) const;
  /// Ids of the present objects, ascending.
  std::vector<int> PresentIds() const;
  /// The body of object `id`, or nullptr if it is not present. Throws for a bad id.
  btRigidBody* object_body(int id);
  const btRigidBody* object_body(int id) const;
  /// Takes object `id` out of the dynamics world (after a grasp, or to build a scene by hand).
  /// Removing an absent object does nothing. Throws for a bad id.
  void RemoveObject(int id);
  /// Puts object `id` at X_WO at rest, adding it if absent (for scenes built in tests). Throws for a
  /// bad id or a non-finite pose.
  void PlaceObject(int id, const Eigen::Isometry3d& X_WO);
  /// Pose of object `id`'s frame in the world (the last pose if it was removed). Throws for a bad
  /// id.
  Eigen::Isometry3d ObjectPose(int id) const;
  /// Pose, velocity and presence of object `id`.
  ObjectState GetObjectState(int id) const;

  /// Every object's state.
  WorldSnapshot Snapshot() const;
  /// Rebuilds a fresh dynamics world, solver and broadphase with the container and the snapshot's
  /// present objects at its poses and velocities. Throws std::invalid_argument if the snapshot has
  /// the wrong object count.
  void Restore(const WorldSnapshot& snapshot);
  /// Restore(Snapshot()): the same state in a fresh dynamics world.
  void Rebuild();

  /// Renders the scene's camera (an internal Camera, built on first use).
  Frame Render();
  /// Changes whenever objects are added, removed, or the dynamics world is rebuilt (renderers
  /// use it to know when to rebuild their scene). Unique over every World of the process.
  uint64_t generation() const;
  /// Physics steps taken since construction.
  int64_t step_count() const;
  /// Unique over every World of the process (renderers tell worlds apart by it).
  uint64_t uid() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace dbp::sim
