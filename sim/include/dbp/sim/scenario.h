// Scenarios: YAML recipes of scenes (fixtures/scenarios/*.yaml), and the seeded Scene they give.
//
// A scenario file (every key optional except `objects`; unknown keys are errors):
//
//   name: bin-45
//   description: "..."            # how the scenario maps to the paper
//   container: {kind: box, inner_size_m: [0.48, 0.39, 0.25], wall_thickness_m: 0.01,
//               floor_thickness_m: 0.01, ground_size_m: [1.2, 1.0], friction: 0.5}
//   objects:                      # the pool; each entry one type, `count` copies (default 1)
//     - {type: tomato_soup_can, count: 2}
//     - {obj: meshes/bottle.obj, mass_kg: 0.2, friction: 0.6, name: bottle}  # relative to the file
//     - {cosmetic: {shape: bottle, diameter_m: 0.04, height_m: 0.1, mass_kg: 0.06}, count: 60}
//   draw: 20                      # optional: draw this many copies from the pool with the seed
//   camera: {height_m: 0.85, x_m: 0, y_m: 0, yaw_deg: 0,       # looking straight down, or
//            eye_m: [x, y, z], target_m: [x, y, z],            # instead of height/x/y/yaw
//            fx: 615, fy: 615, cx: 319.5, cy: 239.5, width: 640, height: 480,
//            max_range_m: 10, mask_shrink_m: 0.005}
//   drop: {mode: pile, batch_size: 8, drop_gap_m: 0.02, steps_between_batches: 90,
//          wall_clearance_m: 0.01, rest_height_tolerance: 0.1}   # the last for mode layer
//   settle: {criterion: motion, max_linear_speed_mps: 0.01, max_angular_speed_radps: 0.3,
//            quiet_steps: 12, timeout_s: 10, escape_margin_m: 0, linear_damping: 0.05,
//            angular_damping: 0.5}                             # criterion: motion | speed
//   physics: {solver_iterations: 50, margin_m: 0.001, separation_cache: true}
//   gripper_urdf: robots/x.urdf   # relative to the file; empty = the default gripper
//   planner: {...}                # planner options (dbp/config.h), kept as YAML text
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "dbp/sim/mesh.h"
#include "dbp/sim/world.h"

namespace dbp::sim {

/// One entry of a scenario's object pool: a catalogue type, an OBJ mesh or a cosmetic container.
struct ObjectEntry {
  /// Catalogue type name (FindCatalogueType), or empty.
  std::string type;
  /// OBJ file (absolute, or already resolved against the scenario file's folder), or empty.
  std::string obj_path;
  /// Cosmetic container options, or none.
  std::optional<CosmeticOptions> cosmetic;
  /// OBJ only: type name (default: the file's stem), mass [kg] (required, > 0) and friction.
  std::string name;
  double mass_kg = 0.0;
  double friction = 0.6;
  /// OBJ only: how closely the parts' hulls are kept and their most vertices
  /// (MeshObjectOptions::hull_tolerance_m, max_hull_vertices).
  double hull_tolerance_m = MeshObjectOptions{}.hull_tolerance_m;
  int max_hull_vertices = MeshObjectOptions{}.max_hull_vertices;
  /// Copies of this type in the pool, in [1, 10000].
  int count = 1;
};

/// A parsed scenario file.
struct Scenario {
  std::string name;
  /// How the scenario maps to the paper (free text).
  std::string description;
  /// The file it came from ("" for text parsed directly), for messages.
  std::string source;
  ContainerSpec container;
  std::vector<ObjectEntry> objects;
  /// 0 = use every copy of the pool; > 0 = draw this many copies (without replacement, seeded);
  /// must not exceed the pool's size.
  int draw = 0;
  CameraSpec camera;
  DropOptions drop;
  SettleOptions settle;
  PhysicsOptions physics;
  std::string gripper_urdf;
  /// The `planner:` section as YAML text (for dbp::ParsePlannerConfig), empty if absent.
  std::string planner_yaml;
};

/// Names of the built-in scenarios ("table-20", "bin-45", "cosmetics"), shipped in
/// fixtures/scenarios/.
std::vector<std::string> BuiltinScenarioNames();

/// A built-in scenario by name, or a scenario YAML file by path (anything containing '/' or ending
/// in ".yaml"/".yml" is a path). Throws std::invalid_argument naming the file and the bad key or
/// value, or listing the built-in names for an unknown name.
Scenario LoadScenario(const std::string& name_or_path);

/// Parses scenario YAML text. `source` names it in messages; relative `obj` and `gripper_urdf`
/// paths are resolved against `base_dir`. Throws std::invalid_argument naming source, key and
/// value.
Scenario ParseScenario(const std::string& yaml_text, const std::string& source,
                       const std::string& base_dir);

/// The scene of a scenario for `seed`: resolves the pool (draws `draw` copies without replacement
/// if set), shuffles the object order (which is the drop order) with the seed, loads OBJ meshes,
/// and validates. The same seed gives the same object list. Throws std::invalid_argument (bad
/// values, unreadable OBJ file).
Scene BuildScene(const Scenario& scenario, uint64_t seed);

}  // namespace dbp::sim
