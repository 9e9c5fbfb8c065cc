// DBP+ (Method::kDbpPlus): DBP with a gripper that knows where its fingers and palm go. Not in
// the paper; docs/algorithm.md ("DBP+") describes it and every option.
//
//   DBP's filter, DBSCAN [top band] and regions ─► candidates: centroid and tops of each cluster
//   x n angles x offsets across the closing line ─► the object along each closing line (its edges,
//   the opening) ─► footprint check of both fingers and the palm (footprint.h) and the reach ─►
//   DBP's cost e on the survivors ─► ranking by height, free depth and e ─► grasps
//
// Planner.h's Plan() runs it for Method::kDbpPlus.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "dbp/candidates.h"
#include "dbp/filter.h"

namespace dbp {

/// Options of DBP+'s candidates, reach and ranking (config key "dbp_plus"). The gripper itself is
/// FootprintOptions (key "footprint").
struct DbpPlusOptions {
  /// Tops inside a cluster: local height maxima (smallest depth) of the cluster's pixels, one per
  /// disc of this radius [m] at the cluster's median depth, in (0, 1]. Default 0.02 m: half the
  /// smallest objects of the scenarios (40 mm bottles), so two touching bottles give two tops.
  double top_radius_m = 0.02;
  /// Tops per cluster used as candidate centres besides the centroid, highest first, 0..64.
  /// Default 4: our choice (more cost time and, in the sweeps, gained nothing measurable).
  int max_tops = 4;
  /// Tops of the whole workspace (local height maxima of the readings, one per disc of
  /// top_radius_m) that lie outside every cluster, used as candidate centres of their own, highest
  /// first, 0..256. The depth filter keeps only the closest p % of the image, and in a pile its
  /// few clusters are often all blocked for the palm; objects a little lower can still be
  /// grasped. Default 16: our choice.
  int max_scene_tops = 16;
  /// Centre offsets across the closing line, each side [m]: 0 (off) or in (0, 0.1]. Along the line
  /// the centre moves to the middle of the object anyway. Default 0.01 m: a quarter of a 40 mm
  /// bottle, half a finger pad.
  double offset_m = 0.01;
  /// The object's edge along a closing line is where the surface lies twice this much below its
  /// top, or, when that gives no edge within the stroke (a low object on a floor), this much [m],
  /// in (0, 1]. Default 0.015 m: our choice; 30 mm reaches past the widest part of a 40 mm
  /// cylinder or a 60 mm ball, whose bulge the fingers must straddle, 15 mm is above the floor
  /// around a 28 mm box.
  double edge_drop_m = 0.015;
  /// Narrowest object along a closing line that is grasped [m], in [0, 1]. Default 0.008 m: our
  /// choice; narrower runs are flying pixels at depth edges of a real sensor, and the thinnest
  /// catalogue object (the screwdriver's shaft) is wider.
  double min_extent_m = 0.008;
  /// The finger tips must reach at least this far below the object's top [m], in (0, 1]. Default
  /// 0.015 m: our choice; a pad that holds less of the object lets it slip.
  double min_grip_m = 0.015;
  /// The finger tips must also reach the object's outline along the closing line: the deeper of
  /// the two last object pixels of the candidate's run (at most the run's drop, 2 edge_drop_m,
  /// below its top). Default true: above it, the pads of a rounded object (a lying can, a ball)
  /// meet a surface that faces upwards, outside their friction cone; docs/results.md ("DBP+
  /// against its targets") measures it. A box's outline lies at its top, and nothing changes.
  bool grip_to_outline = true;
  /// Open the pads wider than the object over their whole width, not only on the closing line:
  /// where the farthest object edge the edge check reads on either side (its five lines across
  /// the pad width) lies beyond the run's end, the opening grows to twice the larger distance from
  /// the centre plus the margin (at most the stroke), if the fingers clear there too; else the
  /// opening stays. Not with a fixed opening (modifier.fixed_width_m). Default true: on the
  /// table, all 11 collisions of DBP+ in the 40-seed sweep were a finger landing on the target's
  /// corner beside the closing line; docs/results.md ("Pads open over their whole width")
  /// measures it.
  bool widen_to_edges = true;
  /// Groups examined (a cluster with its centroid and tops, or a scene top), closest to the camera
  /// first, until this many have a clear grasp, >= 1. Default 6: our choice, for speed (the
  /// ranking prefers high objects anyway).
  int max_clusters = 6;
  /// Clear candidates per cluster whose cost e is computed (the best by height and free depth),
  /// >= 1. Default 8: our choice, for speed.
  int max_evaluated = 8;
  /// Ranking, lower first: score = top depth - grip_weight * free depth + cost_weight_m * min(e,
  /// cost_cap) [m]. grip_weight in [0, 10]: default 0.5 (10 mm more free depth for the fingers is
  /// worth an object 5 mm lower). cost_weight_m in [0, 1]: default 0.01 m (one unit of DBP's e
  /// counts like 10 mm of height). cost_cap in (0, 1e6]: default 10 (e = inf stays finite).
  double grip_weight = 0.5;
  double cost_weight_m = 0.01;
  double cost_cap = 10.0;
  /// Edges facing the pads: a candidate whose object edge on either side slants from the pad's
  /// face by more than this [degrees] (EdgeSlantDeg over the finger width, with the drop that
  /// ended its run), in [0, 90], is taken only as a best-effort grasp (below). 90 turns the
  /// check off. Default 30: a pad on a surface that slants
  /// more meets normals outside the friction cone of pads on plastic or card (mu about 0.5,
  /// 26.6 degrees), such as the side of a tilted bottle closed along its axis or the end of one
  /// closed obliquely; docs/results.md ("DBP+ against its targets") measures it.
  double max_edge_slant_deg = 30.0;
  /// The closing line near the object's middle across it: a candidate whose closing line lies
  /// farther from the middle of the object's extent across it (ObjectAcross, from the point the
  /// pads close about) than this fraction of the half extent, and farther than half the pad
  /// width (FootprintOptions::finger_width_m), is taken only as a best-effort grasp (below), in
  /// [0, 1]; 1 turns the check off. Default 0.5: the pads close within the middle half of the
  /// object. Held near its end, a long object (a lying can) turns about the closing line under
  /// its own weight and slips, and the pads of a closing line near a box's or a can's end meet
  /// its rim; docs/results.md ("DBP+ against its targets") measures it.
  double max_off_centre = 0.5;
  /// When no clear candidate passes the edge and the off-centre checks, take the best clear one
  /// anyway: a best-effort
  /// grasp, its score 1 higher and the plan's message saying so. Off: such a frame gets no_grasp,
  /// its message counting the oblique candidates. Default true: a bin is cleared further, at a
  /// lower success rate per attempt (docs/results.md, "DBP+ against its targets": cosmetics DR
  /// 13.9 -> 16.6 %, GSR 87.2 -> 80.9 %).
  bool best_effort = true;

  /// Throws std::invalid_argument naming the field ("dbp_plus.top_radius_m", ...) and its value.
  void Validate() const;
};

/// The tops of one cluster: the pixels of `region` (members of `pixels`) that are the closest to
/// the camera within `radius_px` of themselves (ties: the earlier pixel in raster order), read on
/// a grid of 4 x 4 px cells (each cell's closest member stands for it), closest first, at most
/// `max_tops`. Throws std::invalid_argument for radius_px not finite and > 0, max_tops < 0, or
/// a member index outside `pixels`.
std::vector<cv::Point> FindTops(const PixelSet& pixels, const Region& region, double radius_px,
                                int max_tops);

struct ObstacleMap;

/// The tops of the whole workspace: on a grid of 4 x 4 px cells, each cell's closest pixel that is
/// a reading inside the workspace (ObstacleMap::known) stands for it, and a cell is a top when no
/// other cell's pixel within top_radius_m (converted at the cell's depth with fx) is closer (ties:
/// the earlier cell in raster order). Closest first, at most `max_tops`. Throws
/// std::invalid_argument for top_radius_m not finite and > 0 or max_tops < 0.
std::vector<cv::Point> FindSceneTops(const ObstacleMap& map, double top_radius_m, int max_tops);

/// How far the object's edges that the two pads face slant from the pads' faces [degrees], for
/// a closing line through `centre_px` along the unit image direction `dir` over an object whose
/// top lies at `top_m`: on five lines parallel to the closing line, at 0, +-0.2 and +-0.4
/// pad_width_m across it (px_per_m pixels a metre), each walked from its point beside the centre
/// outwards on both sides until a pixel has no reading (ObstacleMap::known) or lies more than
/// drop_m below top_m (at most max_px), the edge's position along the line is fitted against the
/// offset by least squares on each side; the larger of the two sides' angles (0: the edge is
/// perpendicular to the closing line). A line whose start is off the object (the pad reaches past
/// its end) or that meets no edge gives no point, and a side with fewer than three points counts
/// as 0. A symmetric bend (a disc's outline, a V) fits as 0. Throws std::invalid_argument for a
/// centre or direction not finite, a direction not of unit length, or a drop, pad width,
/// px_per_m or max_px not finite and > 0.
/// The object across a closing line (ObjectAcross): the signed lateral distances from the
/// closing line to the last object pixel on each side [m], lo_m <= 0 <= hi_m; a side marked open
/// ran to max_px or the image's border still on the object.
struct AcrossExtent {
  double lo_m = 0.0;
  double hi_m = 0.0;
  bool lo_open = false;
  bool hi_open = false;
  /// Whether the centre itself lies on the object (else both distances are 0).
  bool on_object = false;
};

/// How far the object reaches on each side of a closing line through `centre_px` along the unit
/// image direction `dir`, over an object whose top lies at `top_m`: from the centre along the
/// image direction perpendicular to `dir`, both ways in half-pixel steps (at most max_px), the
/// last pixel with a reading (ObstacleMap::known) no more than drop_m below top_m. Each distance
/// is the pixel's lateral position at its own depth less the centre's at top_m, along the
/// perpendicular. Throws std::invalid_argument for a centre or direction not finite, a direction
/// not of unit length, a top not finite, or a drop or max_px not finite and > 0.
AcrossExtent ObjectAcross(const ObstacleMap& map, cv::Point2d centre_px, cv::Point2d dir,
                          double top_m, double drop_m, double max_px);

double EdgeSlantDeg(const ObstacleMap& map, cv::Point2d centre_px, cv::Point2d dir, double top_m,
                    double drop_m, double pad_width_m, double px_per_m, double max_px);

}  // namespace dbp
