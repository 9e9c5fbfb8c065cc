// What dbp-sim hands the planner about its world: the scenario's URDF gripper as the footprint
// options of DBP+ (dbp/footprint.h), and the depth of the container's rim as the camera sees it.
#pragma once

#include <Eigen/Geometry>

#include "dbp/footprint.h"
#include "dbp/sim/gripper.h"

namespace dbp::sim {

/// The footprint of `model` (a top-down grasp, closing along the TCP's x axis): the stroke
/// (MaxOpening), each finger's extent along x_T (thickness) and y_T (pad width) with the fingers
/// fully open, the finger length below the palm (FingerLengthBelowPalm), and the palm boxes'
/// extent along x_T and y_T. The clearances and rim depth are copied from `base`. Throws
/// std::invalid_argument naming the model's source when the result fails
/// FootprintOptions::Validate (e.g. a palm shorter than the open fingers).
FootprintOptions PlannerFootprint(const GripperModel& model, const FootprintOptions& base);

/// The depth along z_C of the closest point of the container's rim (the top face of `interior`,
/// a box in the world frame; for a table its surface), seen by a camera at X_WC [m]. Throws
/// std::invalid_argument if that point is not in front of the camera.
double RimDepth(const Eigen::AlignedBox3d& interior, const Eigen::Isometry3d& X_WC);

/// PlannerFootprint(model, base), with rim_depth_m = RimDepth(interior, X_WC) unless `base` sets
/// one (> 0): what a round hands the planner before each plan.
FootprintOptions WorldFootprint(const GripperModel& model, const FootprintOptions& base,
                                const Eigen::AlignedBox3d& interior,
                                const Eigen::Isometry3d& X_WC);

}  // namespace dbp::sim
