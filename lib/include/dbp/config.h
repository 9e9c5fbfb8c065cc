// Planner options from YAML. Keys mirror the options structs (docs/algorithm.md lists them):
//
//   method: dbp            # dbp | dbp+ | pca | random
//   seed: 0
//   grasps_per_cluster: 1
//   filter:    {keep_fraction: 0.1, background_tolerance_m: 0.01}
//   dbscan:    {eps_px: 10, min_samples: 5}
//   regions:   {top_band_m: 0}
//   candidates: {num_angles: 20}
//   ddi:       {window: 3}
//   evaluator: {max_opening_m: 0.085, c_px: 80, c_fraction: 0, sample_step_px: 1,
//               gmm_mode: points2d,
//               gmm: {max_iterations: 100, tolerance: 1e-3, variance_floor: 1e-3}}
//   modifier:  {margin_m: 0.01, max_opening_m: 0.085, fixed_width_m: 0}
//   reach:     {k: 0.5, min_grip_depth_m: 0, max_grip_depth_m: 0}
//   footprint: {stroke_m: 0.085, finger_width_m: 0.022, finger_thickness_m: 0.01,   # dbp+ only
//               finger_length_m: 0.06, palm_length_m: 0.115, palm_width_m: 0.07,
//               finger_clearance_m: 0.005, palm_clearance_m: 0.005, rim_depth_m: 0}
//   dbp_plus:  {top_radius_m: 0.02, max_tops: 4, offset_m: 0.01, edge_drop_m: 0.015,  # dbp+ only
//               min_grip_m: 0.015, grip_to_outline: true, widen_to_edges: true,
//               max_clusters: 6,
//               max_evaluated: 8, grip_weight: 0.5, cost_weight_m: 0.01, cost_cap: 10,
//               max_edge_slant_deg: 30, max_off_centre: 0.5, best_effort: true}
//
// Missing keys keep their defaults; unknown keys, wrong types and out-of-range values are errors
// that name the key path (e.g. "dbscan.eps_px") and the value.
#pragma once

#include <string>

#include "dbp/planner.h"

namespace dbp {

/// Parses YAML text over `base` (defaults when omitted), then validates the result with
/// PlannerOptions::Validate(). `source` names the text in messages. Throws std::invalid_argument
/// ("<source>:<line>: dbscan.eps_px: expected a number, got 'abc'"; "<source>: <Validate's
/// message>" for out-of-range values).
PlannerOptions ParsePlannerConfig(const std::string& yaml_text, const std::string& source,
                                  const PlannerOptions& base = PlannerOptions());
/// Reads and parses a file (an empty file keeps `base`); throws IoError if it is missing, not a
/// regular file or unreadable, std::invalid_argument ("<path>:<line>: <key path>: ...") if invalid.
PlannerOptions LoadPlannerConfig(const std::string& path,
                                 const PlannerOptions& base = PlannerOptions());
/// Writes the options as YAML, in the layout above with a short comment per key, that
/// ParsePlannerConfig reads back to exactly the same values (`dbp config --print-defaults`).
std::string ToYaml(const PlannerOptions& options);

}  // namespace dbp
