// DBP+'s gripper footprint check on the depth image (not in the paper; docs/algorithm.md, "DBP+").
//
// The gripper descends along +z_C with its closing axis in the image plane. Seen from the camera
// it is three vertical boxes: two fingers (pad width across the closing axis x finger thickness
// along it), whose tips end at the reach depth, and the palm (length along the closing axis x
// width across it), whose underside lies one finger length above the tips. A descent is free when
// no surface lies inside those boxes' paths: every surface point under a finger lies deeper than
// the tips plus a clearance, every surface point under the palm deeper than its underside plus a
// clearance.
//
// The check is done with the intrinsics (perspective): a pixel (u, v) whose obstacle depth is d
// sees the surface point ((u - cx) / fx * d, (v - cy) / fy * d, d) in C, and the point is "under"
// a part when its lateral position (x_C, y_C) lies inside the part's rectangle. Where the depth
// image does not show a surface, the obstacle map puts one (ObstacleMap): a pixel outside the
// workspace, or in a hole (no reading) that reaches the image's border or leaves the workspace,
// counts as an obstacle at the container's rim height (the walls); a hole enclosed by readings
// inside the workspace (a shadow beside a depth edge, a dropout on a surface) as one at the
// deepest reading on its border.
#pragma once

#include <limits>
#include <vector>

#include <opencv2/core.hpp>

#include "dbp/types.h"

namespace dbp {

/// The gripper as the footprint check sees it. Defaults: the 2F-85 model of robots/dbp_2f85.urdf
/// (robots/README.md gives every number's source); `dbp-sim` replaces them with the scenario's
/// URDF gripper. Config key "footprint".
struct FootprintOptions {
  /// Largest opening between the pads [m], in (0, 1]. Default 0.085 m: the 2F-85's stroke
  /// (Robotiq specification). DBP+ never plans a wider opening.
  double stroke_m = 0.085;
  /// Finger pad width, across the closing axis [m], in (0, 1]. Default 0.022 m (2F-85 pads).
  double finger_width_m = 0.022;
  /// Finger thickness, along the closing axis [m], in (0, stroke_m). Default 0.010 m (our
  /// estimate of the pad and its backing, robots/README.md).
  double finger_thickness_m = 0.010;
  /// Length of the fingers below the palm's underside [m], in (0, 1]. Default 0.060 m (our
  /// estimate from the 2F-85's outline, robots/README.md).
  double finger_length_m = 0.060;
  /// Palm (housing) length along the closing axis [m], at least stroke_m + 2 finger_thickness_m
  /// (it carries both fingers fully open), at most 2. Default 0.115 m (robots/README.md).
  double palm_length_m = 0.115;
  /// Palm width across the closing axis [m], at least finger_width_m, at most 2. Default 0.070 m
  /// (robots/README.md).
  double palm_width_m = 0.070;
  /// Every surface point under a finger must lie at least this much deeper than the finger tips
  /// [m], in [0, 0.1]. Default 0.005 m: our choice, 3-4 pixels of depth step at 0.6 m and more
  /// than the simulation's 2 mm descent step.
  double finger_clearance_m = 0.005;
  /// Every surface point under the palm must lie at least this much deeper than the palm's
  /// underside [m], in [0, 0.1]. Default 0.005 m: our choice, as finger_clearance_m.
  double palm_clearance_m = 0.005;
  /// Depth of the obstacles put where the image shows no surface (no reading, or outside the
  /// workspace) [m]: 0 = estimated from the frame (ObstacleMap), else in (0, 1e4]. Default 0: the
  /// planner does not know the container; dbp-sim sets its rim's depth.
  double rim_depth_m = 0.0;
  /// A pixel without a reading inside the workspace, in a hole that reaches the image's border or
  /// the outside of the workspace, with readings inside the workspace within this many pixels
  /// (along both axes) is an obstacle at the deepest of them instead of at the rim (ObstacleMap):
  /// a dropout along a depth step, not a view of the outside. In [0, 16] px, 0 = off. Default 2:
  /// a D435-like sensor loses about half the pixels of every depth step (docs/sim.md), chains 1 to
  /// 3 px wide that join the pile's holes to the bin's walls; 0 left DBP+ blocked under the palm
  /// in most pile frames of such a sensor (docs/results.md).
  int hole_reach_px = 2;

  /// Throws std::invalid_argument naming the field ("footprint.finger_thickness_m", ...) and its
  /// value: negative or zero sizes, a finger thicker than the stroke, a palm shorter than the open
  /// fingers (stroke + 2 thicknesses) or narrower than a pad, clearances outside [0, 0.1].
  void Validate() const;
};

/// What the check reads: the obstacle depth of every pixel, a coarse minimum of it, and the
/// normalised image coordinates of the intrinsics.
struct ObstacleMap {
  /// Side of the coarse cells [px].
  static constexpr int kCell = 4;
  /// CV_32FC1, the depth image's size: the reading where it is valid and inside the workspace;
  /// outside the workspace min(reading, rim_depth_m) (a wall is as high as the rim); where there
  /// is no reading (MakeObstacleMap), rim_depth_m, the deepest reading on the hole's border, or
  /// the deepest reading near the pixel (FootprintOptions::hole_reach_px).
  cv::Mat depth_m;
  /// CV_8UC1, the depth image's size: 1 where depth_m is a reading inside the workspace (a
  /// surface that may be grasped), 0 where it is an obstacle put there.
  cv::Mat known;
  /// CV_8UC1, the depth image's size: 1 inside the workspace, 0 outside.
  cv::Mat inside;
  /// CV_32FC1, the depth image's size: the depth at which the pixel's obstacle lies laterally,
  /// its lateral position being ((u - cx) / fx, (v - cy) / fy) times it: the reading where there
  /// is one (a wall seen outside the workspace stands where the camera saw it, and rises to the
  /// rim there), else the pixel's depth_m, or for a pixel of an open hole near readings the
  /// deepest of them (outside the workspace it then rises to the rim where that reading stands).
  cv::Mat lateral_m;
  /// ceil(width / kCell) x ceil(height / kCell) cells: the minimum of depth_m over each cell
  /// (CV_32FC1), and the pixel that has it (CV_32SC2, (u, v)) with its lateral_m (CV_32FC1).
  cv::Mat coarse_m;
  cv::Mat coarse_px;
  cv::Mat coarse_lateral_m;
  /// The same cells over the known pixels only (readings inside the workspace): the depth of
  /// each cell's closest known pixel (CV_32FC1, +inf where it has none) and the pixel (CV_32SC2,
  /// (u, v), (-1, -1) where none), the first in raster order among equals (FindSceneTops).
  cv::Mat coarse_known_m;
  cv::Mat coarse_known_px;
  /// Side of the blocks [px] that let MinDepthUnder skip or settle whole blocks of pixels.
  static constexpr int kBlock = 8;
  /// ceil(width / kBlock) x ceil(height / kBlock) blocks: the minimum of depth_m over each block
  /// (CV_32FC1), and the lateral bounding box of its pixels' points (CV_64FC4: x min, x max,
  /// y min, y max [m], from lateral_m).
  cv::Mat block_min_m;
  cv::Mat block_box_m;
  /// The depth of the pixels depth_m could not read [m] (FootprintOptions::rim_depth_m, or the
  /// estimate).
  double rim_depth_m = 0.0;
  /// The smallest and largest value of depth_m, the largest of lateral_m [m].
  double min_depth_m = 0.0;
  double max_depth_m = 0.0;
  double max_lateral_m = 0.0;
  /// The largest lateral_m of the pixels whose lateral_m exceeds their depth_m (walls outside the
  /// workspace deeper than the rim) [m], 0 if there is none; +inf (not known) in a map not made
  /// by MakeObstacleMap. MinDepthUnder projects its rectangle no deeper than this and the depth
  /// range it reads.
  double max_raised_lateral_m = std::numeric_limits<double>::infinity();
  /// (u - cx) / fx for every column u, (v - cy) / fy for every row v.
  std::vector<double> xn, yn;
  Intrinsics intrinsics;
  int num_no_reading = 0;  ///< pixels with no reading, speckles included
};

/// Builds the obstacle map. Pixels without a reading: first, a patch of readings that no-reading
/// pixels surround (4-connected, not touching the image's border) and whose area (the sum of
/// (d / fx) (d / fy) over its pixels) is smaller than a finger pad (finger_width_m x
/// finger_thickness_m) joins the hole around it: flying or specular pixels of a real sensor, no
/// surface to grasp or to rest a finger on. Then each hole (8-connected pixels without a reading)
/// that touches the image's border or has a pixel outside the workspace is an obstacle at the rim
/// depth, but for its pixels with valid readings within options.hole_reach_px along both axes
/// (inside the workspace: readings inside it), which stand where the deepest of those readings
/// stands (at min(it, rim) outside the workspace); each other hole one at the deepest reading
/// among its pixels' 4-neighbours.
/// With options.rim_depth_m = 0 the rim depth is estimated, on every 4th pixel of every 4th row:
/// from `background_m` (the empty container, optional, the depth's size) as the 5th percentile of
/// its readings (the container's highest part); without it as the median of the valid readings
/// outside the workspace (objects reaching past the workspace lie among them), or of all valid
/// readings when the workspace is the whole image or nothing outside it has a reading; a frame
/// without any valid reading gets no estimate (throws). Throws std::invalid_argument for a bad
/// image ("depth", "background"), workspace, intrinsics or options.
ObstacleMap MakeObstacleMap(const cv::Mat& depth_m, const Intrinsics& intrinsics,
                            const Workspace& workspace, const FootprintOptions& options,
                            const cv::Mat& background_m = cv::Mat());

/// A rectangle in the lateral (x_C, y_C) plane: centre, unit axis (the closing direction) and
/// half-sizes along and across it [m].
struct LateralRect {
  cv::Point2d center_m;
  cv::Point2d axis{1.0, 0.0};
  double half_along_m = 0.0;
  double half_across_m = 0.0;
};

/// The smallest obstacle depth among the surface points under `rect` whose depth lies in
/// [near_m, far_m] [m]; +inf when there is none. With `coarse`, each coarse cell counts as one
/// point: its closest pixel's (4^2 times fewer points; a closer pixel hides the others of its
/// cell, up to 3 px away). The scan stops as soon as a point shallower than `stop_below_m` is
/// found (that value is then returned; pass 0 to scan everything): at full resolution it tries the
/// surface under the rectangle's centre first, then the blocks, so which such point it returns
/// depends on that order; whether there is one does not.
double MinDepthUnder(const ObstacleMap& map, const LateralRect& rect, double near_m, double far_m,
                     double stop_below_m, bool coarse);

/// The three parts of a top-down grasp with opening `opening_m`, centre `center_m` (lateral, in C)
/// and closing axis `axis` (unit, in the x_C-y_C plane).
struct GripperRects {
  LateralRect finger[2];  ///< the finger at -axis, then the one at +axis
  LateralRect palm;
};
GripperRects MakeGripperRects(const FootprintOptions& options, cv::Point2d center_m,
                              cv::Point2d axis, double opening_m);

/// Result of checking one grasp.
struct FootprintCheck {
  double finger_floor_m = 0.0;  ///< smallest depth under either finger [m] (+inf: nothing)
  double palm_floor_m = 0.0;    ///< smallest depth under the palm [m] (+inf: nothing)
  /// finger_floor_m >= tip_depth_m + finger_clearance_m (within 1 nm of rounding)
  bool fingers_clear = false;
  /// palm_floor_m >= tip_depth_m - finger_length_m + palm_clearance_m (within 1 nm)
  bool palm_clear = false;
  bool Clear() const { return fingers_clear && palm_clear; }
};

/// Checks a grasp whose finger tips end at `tip_depth_m` along z_C, at full resolution. Throws
/// std::invalid_argument for a non-finite centre, axis or depth, or an opening outside
/// (0, stroke_m].
FootprintCheck CheckFootprint(const ObstacleMap& map, const FootprintOptions& options,
                              cv::Point2d center_m, cv::Point2d axis, double opening_m,
                              double tip_depth_m);

}  // namespace dbp
