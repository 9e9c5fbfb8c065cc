// The world's-ceiling planner: a simulation-only grasp planner that reads the ground truth (every
// object's pose and collision shape, the container, the gripper model) instead of the depth
// image. It answers "what does a planner that knows the exact scene achieve in this world?": if
// it fails, either the world or the trial is wrong, or a real robot would fail there too.
//
// It never looks at the outcome of the grasp it proposes (no trial in a copy of the world). Per
// attempt: the objects whose top the camera sees, highest first; for each, top-down grasps with
// the closing direction every angle_step_deg and the centre on and beside the object's centre of
// mass; the opening is the object's extent along the closing direction inside the finger pads'
// band (its exact cross-section, from the convex parts' surfaces) plus a margin; the whole gripper
// (palm and both fingers at that opening, grown by a clearance) is swept down the vertical
// descent against every other object, the target and the container with Bullet's
// convexSweepTest, and the reach is as deep as the sweep lets every part go (a candidate whose
// way down the rendered top view already shows blocked is not swept: OracleOptions::top_view).
// Grasps whose two pad contacts are antipodal (both surface normals within the friction cone of
// the closing line, each pad meeting its surface over at least min_contact_height_m) come first,
// then the lowest cost: normals best opposed, centre closest to the centre of mass, and the
// narrowest cross-section (OracleCandidate::cost). A collision-free candidate stays antipodal only
// if the pads, between the finger tips the sweep reached and the object's top, still meet
// surfaces that way (AtReach: a round object gripped above its widest part is squeezed out, a pad
// on a rim is levered off). The object's first candidate in that order that is antipodal at its
// reach is its grasp, moved midway between the two surfaces the pads meet there (if that descent
// too is free and antipodal), so that both pads touch together; the first object with one is
// grasped. Failing that, of the collision-free grasps tried, the one whose pads meet the best
// opposed normals at its reach is a best-effort grasp (OracleCounts::best_effort). The grasp's
// score is the pads' normal deviation in friction cones, plus 1 for a best-effort grasp: below 1
// means antipodal.
//
// Frames and units as in world.h and trial.h (W: z up, floor at z = 0; TCP frame T: x_T closing,
// z_T approach). The result is a dbp::PlanResult in the camera frame, like every planner's, so it
// runs through the same round, records, summary and pictures.
#pragma once

#include <cmath>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "dbp/planner.h"
#include "dbp/sim/catalogue.h"
#include "dbp/sim/gripper.h"
#include "dbp/sim/trial.h"
#include "dbp/sim/world.h"

class btBoxShape;

namespace dbp::sim {

struct OracleTopView;

struct OracleOptions {
  /// Closing directions every this many degrees over [0, 180), in [1, 10]. Default 10 (the
  /// coarsest the world's-ceiling issue allows; 18 directions).
  double angle_step_deg = 10.0;
  /// Grasp centres on the closing line through the centre of mass and on lines this far beside
  /// it on both sides [m], in [0.001, 0.05]. Default 8 mm: a third of the 22 mm pad.
  double offset_step_m = 0.008;
  /// Lines beside the centre of mass on each side, in [0, 10]. Default 2 (5 lines: 0, +-8,
  /// +-16 mm).
  int offset_count = 2;
  /// The opening is the object's extent plus this on each side [m], in [0, 0.05]. Default 6 mm:
  /// a 2F-85 with 85 mm of stroke then takes objects up to 73 mm across.
  double opening_margin_m = 0.006;
  /// Where the stroke does not leave opening_margin_m, down to this per side [m], in
  /// [0, opening_margin_m]. Default 3 mm: objects up to 79 mm across.
  double min_opening_margin_m = 0.003;
  /// The gripper's boxes are grown by this on every side in the descent sweeps [m], in
  /// [0, 0.01]. Default 2 mm: the trial checks contacts every 2 mm, and a sweep that only just
  /// clears would leave the result to rounding. Must stay below min_opening_margin_m.
  double clearance_m = 0.002;
  /// The finger tips stop this far above the floor [m], in [0, 0.05]. Default 2 mm.
  double tip_clearance_m = 0.002;
  /// The pads must reach at least this far below the object's top [m] (or 60 % of the object's
  /// height, if less), in [0.001, 0.1]. Default 20 mm: a third of the 2F-85's 60 mm finger.
  double min_grip_depth_m = 0.02;
  /// Each pad must meet its surface (within 1 mm of the object's extreme along the closing line)
  /// over at least this height [m], in [0, 0.03]. Default 3 mm: a pad that meets only a rim, the
  /// body's top edge of a standing bottle beside its 24 mm cap, is levered off it. Measured on
  /// the oracle, seeds 1-10: at 1 mm (without the centring) no grasp changed; at 3 mm (with it)
  /// its antipodal grasps held 96.9 % / 97.4 % in bin-45 / cosmetics against 91.9 / 92.5 %
  /// without the rule.
  double min_contact_height_m = 0.003;
  /// Objects with fewer pixels in the noise-free id image are not candidates (their top is not
  /// visible), in [1, 10000]. Default 20 px (about 8 x 8 mm at the bin floor).
  int min_visible_px = 20;
  /// Friction coefficient of the finger pads (the trial's; the friction cone of a pad contact is
  /// atan(pad_friction * object friction), Bullet's product of the two), in (0, 5]. Default 1.0
  /// (GripperPhysicsOptions::finger_friction).
  double pad_friction = 1.0;
  /// The trial's start above the highest point of the scene [m] (TrialOptions::
  /// start_clearance_m), where the sweeps start, in [0.001, 1]. Default 0.03.
  double start_clearance_m = 0.03;
  /// Surface tolerance of the objects' tessellations [m], in [1e-4, 0.005]. Default 0.25 mm: a
  /// 66 mm can gets facets of about 14 degrees, so a facet's normal is within 7 degrees of the
  /// surface's (at 1 mm, 36-degree facets made a pad contact 35 degrees up the can look 18
  /// degrees up, inside the friction cone).
  double mesh_error_m = 0.00025;

  /// Rejects candidates whose way down the rendered top view already shows blocked before
  /// sweeping them (OracleTopView in oracle.cpp); false sweeps every candidate. The plans are the
  /// same either way (`Oracle.TheTopViewChangesNoPlan`); over cosmetics seeds 1-4 it cut the
  /// oracle's plan time from 13.6 to 3.3 s.
  bool top_view = true;

  /// Throws std::invalid_argument naming the field ("oracle.<field>") and the bad value.
  void Validate() const;
};

/// One candidate of the oracle, in the world.
struct OracleCandidate {
  int object_id = 0;
  double yaw_rad = 0.0;        ///< closing direction from +x_W towards +y_W
  Eigen::Vector2d centre_xy = Eigen::Vector2d::Zero();  ///< grasp centre [m]
  double width_m = 0.0;        ///< opening before the descent [m]
  double extent_m = 0.0;       ///< the object's extent along the closing direction in the band
  double normal_angle_rad = 0.0;  ///< the larger of the two pad contacts' normal deviations
  /// The smaller of the two pads' contact heights: how far up and down the surface within 1 mm
  /// of the object's extreme along the closing line reaches inside the band [m]
  double contact_height_m = 0.0;
  /// both deviations within the friction cone and both contact heights at least
  /// OracleOptions::min_contact_height_m
  bool antipodal = false;
  double com_offset_m = 0.0;   ///< horizontal distance of the centre from the centre of mass
  /// The ranking cost among candidates of the same antipodality (lower is better):
  /// normal_angle / friction-cone angle + com_offset / pad width + extent / stroke.
  double cost = 0.0;
};

/// Why candidates were rejected in one plan (for the no-grasp message and the tests).
struct OracleCounts {
  int objects_visible = 0;
  int candidates = 0;     ///< enumerated (every object, direction and line that met the object)
  int too_wide = 0;       ///< wider than the stroke allows
  int blocked = 0;        ///< the sweep stopped the fingers or the palm above the grip depth
  int blocked_in_view = 0;  ///< of those, found blocked in the top view without a sweep
  int avoided = 0;        ///< in a place to avoid (PlanInput::avoid)
  /// collision-free, antipodal in the full pad band, but not between the finger tips the sweep
  /// reached and the object's top (the fingers stop above the widest part of a round object)
  int shallow = 0;
  int swept = 0;          ///< descents swept
  int best_effort = 0;    ///< the chosen grasp is not antipodal (no visible object had one)
};

/// The oracle of one World: keeps the objects' tessellations. Not thread-safe (one per round).
class Oracle {
 public:
  /// Throws std::invalid_argument for invalid options.
  Oracle(const Scene& scene, GripperModel gripper, const OracleOptions& options = OracleOptions());

  /// Plans on `world` as it is now. `input` gives the places to avoid and the intrinsics (its
  /// depth image is not used); the camera pose is the scene's. kNoGrasp with the counts when no
  /// visible object has a collision-free grasp. The grasp's cluster_id is the object id.
  PlanResult Plan(World& world, const PlanInput& input);
  /// The counts of the last Plan.
  const OracleCounts& counts() const { return counts_; }

  /// Every candidate of object `id` in the order the oracle tries them (no sweep), for tests.
  std::vector<OracleCandidate> Candidates(const World& world, int id) const;

  /// Candidate `c` as its pads meet object c.object_id on `world` with the finger tips at tip_z
  /// [m] (the TCP height): the extent, the normals and the contact height between tip_z and the
  /// object's top; the centre moved along the closing line to midway between the two surfaces
  /// there and the opening their extent plus opening_margin_m (within the stroke); antipodal if
  /// `c` is and both pads meet surfaces within the friction cone over at least
  /// min_contact_height_m. Plan judges every collision-free candidate this way at its reach.
  OracleCandidate AtReach(const World& world, const OracleCandidate& c, double tip_z) const;

  /// Every visible object's collision-free antipodal grasps on `world` as it is now (the sweep
  /// and the antipodal test at the reach, as Plan does), at most `max_per_object` per object in
  /// the oracle's order (best first), highest object first: the labels of the ANN's training
  /// data (sim/dataset.h). The grasps are in the camera frame; cluster_id is the object id and
  /// score the candidate's cost. Throws std::invalid_argument if max_per_object < 1.
  std::vector<Grasp> AntipodalGrasps(World& world, int max_per_object);

 private:
  struct Visible {
    int id;
    double top;
    double bottom;
  };
  // Where the descent sweeps start and end, and the gripper's grown boxes.
  struct Descent {
    double start_z = 0.0;
    double z_min = 0.0;
    std::vector<std::unique_ptr<btBoxShape>> shapes;
    std::shared_ptr<const OracleTopView> view;  // blocked descents found without a sweep
  };
  std::vector<Visible> VisibleObjects(const World& world, const Frame& frame) const;
  Descent MakeDescent(const World& world, const Frame& frame) const;
  // The lowest TCP height the whole gripper reaches above candidate `c` (it stops sweeping once
  // above `limit`).
  double ReachOf(const World& world, const Descent& descent, const OracleCandidate& c,
                 double limit) const;
  Grasp ToGrasp(const OracleCandidate& c, double reach_z, double score) const;
  struct Mesh {
    std::vector<Eigen::Vector3d> vertices;  // object frame
    std::vector<Eigen::Vector3i> triangles;
  };
  // One object's tessellation at its current pose.
  struct Posed {
    std::vector<Eigen::Vector3d> vertices;  // world frame
    std::vector<Eigen::Vector3d> normals;   // per triangle, world frame
    const std::vector<Eigen::Vector3i>* triangles = nullptr;
    double top = 0.0, bottom = 0.0;
    Eigen::Vector2d com = Eigen::Vector2d::Zero();
  };
  Posed Pose(const World& world, int id) const;
  std::vector<OracleCandidate> Candidates(const Posed& object, int id) const;
  OracleCandidate AtReach(const Posed& object, const OracleCandidate& c, double tip_z) const;
  // `placed` (its centre and opening) judged as `at` found its pads meet the object.
  static OracleCandidate Judged(const OracleCandidate& placed, const OracleCandidate& at);
  // The friction cone's half-angle of a pad on object `id` [rad].
  double ConeOf(int id) const;
  double PadWidth() const;
  Scene scene_;
  GripperModel gripper_;
  OracleOptions options_;
  std::vector<Mesh> meshes_;  // index id - 1
  OracleCounts counts_;
};

/// Default oracle options matched to a trial: its pad friction and start clearance.
OracleOptions OracleOptionsFor(const TrialOptions& trial);

/// A RoundOptions::plan_function that plans with an Oracle on `world` (which must outlive it).
std::function<PlanResult(const PlanInput&, const PlannerOptions&)> OraclePlanFunction(
    World& world, const GripperModel& gripper, const OracleOptions& options = OracleOptions());

}  // namespace dbp::sim
