// The JSON form of a plan result (the schema `dbp plan --json` writes; README documents it):
//
// {"status": "ok" | "no_grasp", "message": "...", "method": "dbp",
//  "timing_ms": {"filter": 0.1, ..., "total": 1.2},
//  "image": {"width": 640, "height": 480},
//  "counts": {"valid": N, "kept": N, "clusters": N, "noise": N, "candidates": N},
//  "grasps": [{"rank": 0, "cluster_id": 3, "angle_index": 7, "center_px": [u, v],
//              "angle_deg": 63.0, "width_px": 51.2, "width_m": 0.042, "reach_depth_m": 0.61,
//              "position_m": [x, y, z], "rotation": [[...], [...], [...]],   // R_CG, rows
//              "score": 0.0, "terms": {"d_p":..., "d_h":..., "w_c":..., "x_d":..., "e":...,
//                                       "p": [...], "h_m": [...], "x_px": [...],
//                                       "num_samples": N, "gmm_iterations": N,
//                                       "gmm_converged": true}}]}
//
// Units: pixels (_px, center_px), metres (_m, position_m = p_CG), degrees (angle_deg). "rotation"
// is R_CG by rows; "terms" holds the DBP cost terms (paper eqs. 2-5; default values for the
// baselines). "image" and "counts" come from PlanResult::diagnostics. Objects are written with
// their keys in alphabetical order. Non-finite numbers (e.g. an infinite cost) are written as
// null.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "dbp/planner.h"

namespace dbp {

/// The JSON form of `result`, planned with `method`. Every grasp of the result is written.
nlohmann::json ToJson(const PlanResult& result, Method method);

/// Reads back the grasps and status of a JSON result (e.g. from an external planner). Throws
/// std::invalid_argument naming the field and what was expected (e.g. "grasps[0].center_px:
/// missing (expected [u, v] in pixels)") for a malformed document: the first problem the
/// collecting overload below finds.
/// Required: "status" and "grasps"; per grasp "center_px", "angle_deg", "width_px", "width_m",
/// "reach_depth_m", "position_m" and "rotation" (a rotation matrix within 1e-6).
/// Optional: "message", "timing_ms", per grasp "score" (default +inf, as null), "cluster_id"
/// (default -1: not from a cluster), "angle_index" (default -1) and "terms" (default-constructed CostTerms; inside it every key is
/// optional). A null "score", "terms.e" or "terms.w_c" reads as +inf, any other null cost term
/// as NaN. Other keys ("method", "image", "counts", "rank") are ignored; diagnostics stay empty.
/// docs/plan-answer.schema.json is the same schema as a JSON Schema.
PlanResult PlanResultFromJson(const nlohmann::json& document);

/// At most this many problems are listed by the collecting reader (then one line saying that
/// more were left out).
constexpr std::size_t kMaxPlanJsonProblems = 50;

/// The same reader, but it never throws: every problem is appended to `problems` (each
/// "field: what was expected, got ...", in document order) and the fields that could be read are
/// returned. The document is valid iff no problem was added.
PlanResult PlanResultFromJson(const nlohmann::json& document, std::vector<std::string>* problems);

}  // namespace dbp
