#include "dbp/sim/planner_gripper.h"

#include <algorithm>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace dbp::sim {
namespace {

// Extent [m] of a link's boxes along the unit axes x and y of the frame T, the link's frame
// being X_TL in T.
Eigen::Vector2d Extent(const GripperLink& link, const Eigen::Isometry3d& X_TL) {
  double lo[2] = {std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity()};
  double hi[2] = {-lo[0], -lo[1]};
  for (const GripperBox& box : link.boxes) {
    const Eigen::Isometry3d X_TB = X_TL * box.X_LB;
    for (int axis = 0; axis < 2; ++axis) {
      const double c = X_TB.translation()[axis];
      double half = 0.0;
      for (int i = 0; i < 3; ++i) half += 0.5 * std::abs(X_TB.linear()(axis, i)) * box.size_m[i];
      lo[axis] = std::min(lo[axis], c - half);
      hi[axis] = std::max(hi[axis], c + half);
    }
  }
  return {hi[0] - lo[0], hi[1] - lo[1]};
}

}  // namespace

FootprintOptions PlannerFootprint(const GripperModel& model, const FootprintOptions& base) {
  FootprintOptions o = base;
  const Eigen::Isometry3d X_TP = model.X_PT.inverse();
  // Fully open: both joints at their lower limit (q = lower along the joint axis).
  const auto finger = [&](const GripperLink& link, const FingerJoint& joint) {
    Eigen::Isometry3d X_PL = joint.X_PJ;
    X_PL.translate(joint.lower_m * joint.axis_J);
    return Extent(link, X_TP * X_PL);
  };
  const Eigen::Vector2d left = finger(model.left, model.left_joint);
  const Eigen::Vector2d right = finger(model.right, model.right_joint);
  const Eigen::Vector2d palm = Extent(model.palm, X_TP);
  o.stroke_m = model.MaxOpening();
  o.finger_thickness_m = std::max(left.x(), right.x());
  o.finger_width_m = std::max(left.y(), right.y());
  o.finger_length_m = model.FingerLengthBelowPalm();
  o.palm_length_m = palm.x();
  o.palm_width_m = palm.y();
  try {
    o.Validate();
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(model.source + ": the gripper's footprint: " + e.what());
  }
  return o;
}

double RimDepth(const Eigen::AlignedBox3d& interior, const Eigen::Isometry3d& X_WC) {
  const Eigen::Isometry3d X_CW = X_WC.inverse();
  double depth = std::numeric_limits<double>::infinity();
  const double z = interior.max().z();
  for (const double x : {interior.min().x(), interior.max().x()}) {
    for (const double y : {interior.min().y(), interior.max().y()}) {
      depth = std::min(depth, (X_CW * Eigen::Vector3d(x, y, z)).z());
    }
  }
  if (!(depth > 0.0 && depth <= 1e4)) {
    std::ostringstream os;
    os << "RimDepth: the container's rim lies at depth " << depth
       << " m along the camera axis, expected it in front of the camera (0, 1e4]";
    throw std::invalid_argument(os.str());
  }
  return depth;
}

FootprintOptions WorldFootprint(const GripperModel& model, const FootprintOptions& base,
                                const Eigen::AlignedBox3d& interior,
                                const Eigen::Isometry3d& X_WC) {
  FootprintOptions o = PlannerFootprint(model, base);
  if (o.rim_depth_m == 0.0) o.rim_depth_m = RimDepth(interior, X_WC);
  return o;
}

}  // namespace dbp::sim
