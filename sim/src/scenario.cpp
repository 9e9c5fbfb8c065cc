#include "dbp/sim/scenario.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <map>
#include <random>
#include <set>
#include <sstream>
#include <stdexcept>
#include <utility>

#include <yaml-cpp/yaml.h>

#include "dbp/sim/mesh.h"

#ifndef DBP_SCENARIOS_DIR
#define DBP_SCENARIOS_DIR "fixtures/scenarios"
#endif

namespace dbp::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;
namespace fs = std::filesystem;

uint64_t SplitMix(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}
double Uniform(std::mt19937_64& rng) { return (rng() >> 11) * (1.0 / 9007199254740992.0); }

// Reads typed values out of YAML nodes; every error names the source and the key path.
class Reader {
 public:
  explicit Reader(std::string source) : source_(std::move(source)) {}

  [[noreturn]] void Fail(const std::string& path, const std::string& what) const {
    throw std::invalid_argument(source_ + ": " + path + " " + what);
  }

  static std::string Show(const YAML::Node& n) {
    if (n.IsScalar()) return "'" + n.Scalar() + "'";
    YAML::Emitter e;
    e << YAML::Flow << n;
    return e.c_str();
  }

  void Map(const YAML::Node& n, const std::string& path, const std::set<std::string>& keys) const {
    if (!n.IsMap()) Fail(path, "= " + Show(n) + " must be a mapping");
    for (const auto& kv : n) {
      if (!kv.first.IsScalar()) {
        Fail(path.empty() ? "(top level)" : path, "has a key " + Show(kv.first) +
                                                      " that is not a plain name");
      }
      const std::string key = kv.first.Scalar();
      if (!keys.count(key)) {
        std::string valid;
        for (const auto& k : keys) valid += (valid.empty() ? "" : ", ") + k;
        Fail(path.empty() ? key : path + "." + key, "is not a known key (known: " + valid + ")");
      }
    }
  }

  double Double(const YAML::Node& n, const std::string& path) const {
    double v = 0.0;
    if (!n.IsScalar() || !YAML::convert<double>::decode(n, v) || !std::isfinite(v)) {
      Fail(path, "= " + Show(n) + " is not a finite number");
    }
    return v;
  }
  int Int(const YAML::Node& n, const std::string& path) const {
    const double v = Double(n, path);
    if (v != std::floor(v) || std::abs(v) > 2e9) Fail(path, "= " + Show(n) + " is not an integer");
    return static_cast<int>(v);
  }
  std::string String(const YAML::Node& n, const std::string& path) const {
    if (!n.IsScalar()) Fail(path, "= " + Show(n) + " is not a string");
    return n.Scalar();
  }
  // One of the named values; anything else is refused with the names in their order.
  template <typename E>
  E Choice(const YAML::Node& n, const std::string& path,
           std::initializer_list<std::pair<const char*, E>> choices) const {
    const std::string text = String(n, path);
    std::string names;
    for (const auto& [name, value] : choices) {
      if (text == name) return value;
      names += (names.empty() ? "" : ", ") + std::string(name);
    }
    Fail(path, "= '" + text + "' is not one of: " + names);
  }
  Eigen::VectorXd Vector(const YAML::Node& n, const std::string& path, int size) const {
    if (!n.IsSequence() || static_cast<int>(n.size()) != size) {
      Fail(path, "= " + Show(n) + " must be a list of " + std::to_string(size) + " numbers");
    }
    Eigen::VectorXd v(size);
    for (int i = 0; i < size; ++i) v[i] = Double(n[i], path + "[" + std::to_string(i) + "]");
    return v;
  }
  // Runs `validate`, prefixing its message with the source.
  template <typename F>
  void Validated(F validate) const {
    try {
      validate();
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(source_ + ": " + e.what());
    }
  }
  const std::string& source() const { return source_; }

 private:
  std::string source_;
};

std::string Resolve(const std::string& base_dir, const std::string& path) {
  if (path.empty() || fs::path(path).is_absolute() || base_dir.empty()) return path;
  return (fs::path(base_dir) / path).lexically_normal().string();
}

void ReadContainer(const Reader& r, const YAML::Node& n, ContainerSpec* c) {
  r.Map(n, "container",
        {"kind", "inner_size_m", "wall_thickness_m", "floor_thickness_m", "ground_size_m",
         "friction"});
  if (n["kind"]) {
    c->kind = r.Choice(n["kind"], "container.kind",
                       {std::pair{"box", ContainerSpec::Kind::kBox},
                        std::pair{"table", ContainerSpec::Kind::kTable}});
    if (c->kind == ContainerSpec::Kind::kTable) c->inner_size_m.z() = 0.0;
  }
  if (n["inner_size_m"]) {
    if (c->kind == ContainerSpec::Kind::kTable && n["inner_size_m"].IsSequence() &&
        n["inner_size_m"].size() == 2) {
      c->inner_size_m << r.Vector(n["inner_size_m"], "container.inner_size_m", 2), 0.0;
    } else {
      c->inner_size_m = r.Vector(n["inner_size_m"], "container.inner_size_m", 3);
    }
  }
  if (n["wall_thickness_m"]) {
    c->wall_thickness_m = r.Double(n["wall_thickness_m"], "container.wall_thickness_m");
  }
  if (n["floor_thickness_m"]) {
    c->floor_thickness_m = r.Double(n["floor_thickness_m"], "container.floor_thickness_m");
  }
  if (n["ground_size_m"]) c->ground_size_m = r.Vector(n["ground_size_m"], "container.ground_size_m", 2);
  if (n["friction"]) c->friction = r.Double(n["friction"], "container.friction");
  r.Validated([c] { c->Validate(); });
}

CosmeticOptions ReadCosmetic(const Reader& r, const YAML::Node& n, const std::string& path) {
  CosmeticOptions o;
  if (n.IsNull()) return o;
  r.Map(n, path,
        {"shape", "diameter_m", "height_m", "cap_diameter_fraction", "cap_height_fraction",
         "mass_kg", "friction"});
  if (n["shape"]) {
    o.shape = r.Choice(n["shape"], path + ".shape",
                       {std::pair{"cylinder", CosmeticShape::kCylinder},
                        std::pair{"bottle", CosmeticShape::kBottle}});
  }
  if (n["diameter_m"]) o.diameter_m = r.Double(n["diameter_m"], path + ".diameter_m");
  if (n["height_m"]) o.height_m = r.Double(n["height_m"], path + ".height_m");
  if (n["cap_diameter_fraction"]) {
    o.cap_diameter_fraction = r.Double(n["cap_diameter_fraction"], path + ".cap_diameter_fraction");
  }
  if (n["cap_height_fraction"]) {
    o.cap_height_fraction = r.Double(n["cap_height_fraction"], path + ".cap_height_fraction");
  }
  if (n["mass_kg"]) o.mass_kg = r.Double(n["mass_kg"], path + ".mass_kg");
  if (n["friction"]) o.friction = r.Double(n["friction"], path + ".friction");
  r.Validated([&o] { o.Validate(); });
  return o;
}

void ReadObjects(const Reader& r, const YAML::Node& n, const std::string& base_dir,
                 std::vector<ObjectEntry>* out) {
  if (!n.IsSequence() || n.size() == 0) {
    r.Fail("objects", "= " + Reader::Show(n) + " must be a non-empty list");
  }
  for (size_t i = 0; i < n.size(); ++i) {
    const std::string path = "objects[" + std::to_string(i) + "]";
    const YAML::Node e = n[i];
    r.Map(e, path,
          {"type", "obj", "cosmetic", "name", "mass_kg", "friction", "hull_tolerance_m",
           "max_hull_vertices", "count"});
    ObjectEntry entry;
    const int kinds = (e["type"] ? 1 : 0) + (e["obj"] ? 1 : 0) + (e["cosmetic"] ? 1 : 0);
    if (kinds != 1) r.Fail(path, "must have exactly one of: type, obj, cosmetic");
    if (e["type"]) {
      entry.type = r.String(e["type"], path + ".type");
      r.Validated([&] { FindCatalogueType(entry.type, path + ".type"); });
      if (e["name"] || e["mass_kg"] || e["friction"] || e["hull_tolerance_m"] ||
          e["max_hull_vertices"]) {
        r.Fail(path,
               "name, mass_kg, friction, hull_tolerance_m and max_hull_vertices apply to obj "
               "entries only");
      }
    }
    if (e["obj"]) {
      entry.obj_path = Resolve(base_dir, r.String(e["obj"], path + ".obj"));
      if (!e["mass_kg"]) r.Fail(path + ".mass_kg", "is required for an obj entry");
      entry.mass_kg = r.Double(e["mass_kg"], path + ".mass_kg");
      if (!(entry.mass_kg > 0)) r.Fail(path + ".mass_kg", "= " + Reader::Show(e["mass_kg"]) + " must be > 0");
      if (e["friction"]) entry.friction = r.Double(e["friction"], path + ".friction");
      if (!(entry.friction >= 0 && entry.friction <= 10)) {
        r.Fail(path + ".friction", "= " + Reader::Show(e["friction"]) + " is outside [0, 10]");
      }
      if (e["name"]) entry.name = r.String(e["name"], path + ".name");
      if (e["hull_tolerance_m"]) {
        entry.hull_tolerance_m = r.Double(e["hull_tolerance_m"], path + ".hull_tolerance_m");
        if (!(entry.hull_tolerance_m >= 0 && entry.hull_tolerance_m <= 0.01)) {
          r.Fail(path + ".hull_tolerance_m",
                 "= " + Reader::Show(e["hull_tolerance_m"]) + " is outside [0, 0.01]");
        }
      }
      if (e["max_hull_vertices"]) {
        entry.max_hull_vertices = r.Int(e["max_hull_vertices"], path + ".max_hull_vertices");
        if (entry.max_hull_vertices < 8 || entry.max_hull_vertices > 1000000) {
          r.Fail(path + ".max_hull_vertices",
                 "= " + std::to_string(entry.max_hull_vertices) + " is outside [8, 1000000]");
        }
      }
    }
    if (e["cosmetic"]) {
      entry.cosmetic = ReadCosmetic(r, e["cosmetic"], path + ".cosmetic");
      if (e["name"] || e["mass_kg"] || e["friction"] || e["hull_tolerance_m"] ||
          e["max_hull_vertices"]) {
        r.Fail(path,
               "name, mass_kg and friction go inside cosmetic (mass_kg, friction); "
               "hull_tolerance_m and max_hull_vertices apply to obj entries only");
      }
    }
    if (e["count"]) {
      entry.count = r.Int(e["count"], path + ".count");
      if (entry.count < 1 || entry.count > 10000) {
        r.Fail(path + ".count", "= " + std::to_string(entry.count) + " is outside [1, 10000]");
      }
    }
    out->push_back(entry);
  }
}

void ReadCamera(const Reader& r, const YAML::Node& n, CameraSpec* cam) {
  r.Map(n, "camera",
        {"height_m", "x_m", "y_m", "yaw_deg", "eye_m", "target_m", "fx", "fy", "cx", "cy",
         "width", "height", "max_range_m", "mask_shrink_m"});
  const bool look_down = n["height_m"] || n["x_m"] || n["y_m"] || n["yaw_deg"];
  const bool look_at = n["eye_m"] || n["target_m"];
  if (look_down && look_at) {
    r.Fail("camera", "takes either height_m/x_m/y_m/yaw_deg or eye_m/target_m, not both");
  }
  if (look_down) {
    const double h = n["height_m"] ? r.Double(n["height_m"], "camera.height_m") : 0.85;
    const double x = n["x_m"] ? r.Double(n["x_m"], "camera.x_m") : 0.0;
    const double y = n["y_m"] ? r.Double(n["y_m"], "camera.y_m") : 0.0;
    const double yaw = n["yaw_deg"] ? r.Double(n["yaw_deg"], "camera.yaw_deg") : 0.0;
    if (!(h > 0)) r.Fail("camera.height_m", "= " + Reader::Show(n["height_m"]) + " must be > 0");
    cam->X_WC = LookDown(h, x, y, yaw * kPi / 180.0);
  }
  if (look_at) {
    if (!n["eye_m"] || !n["target_m"]) r.Fail("camera", "needs both eye_m and target_m");
    const Eigen::Vector3d eye = r.Vector(n["eye_m"], "camera.eye_m", 3);
    const Eigen::Vector3d target = r.Vector(n["target_m"], "camera.target_m", 3);
    r.Validated([&] { cam->X_WC = LookAt(eye, target); });
  }
  Intrinsics& k = cam->intrinsics;
  if (n["fx"]) k.fx = r.Double(n["fx"], "camera.fx");
  if (n["fy"]) k.fy = r.Double(n["fy"], "camera.fy");
  if (n["width"]) k.width = r.Int(n["width"], "camera.width");
  if (n["height"]) k.height = r.Int(n["height"], "camera.height");
  // A new size moves the default principal point to the new centre.
  k.cx = n["cx"] ? r.Double(n["cx"], "camera.cx") : (k.width - 1) / 2.0;
  k.cy = n["cy"] ? r.Double(n["cy"], "camera.cy") : (k.height - 1) / 2.0;
  if (n["max_range_m"]) cam->max_range_m = r.Double(n["max_range_m"], "camera.max_range_m");
  if (n["mask_shrink_m"]) cam->mask_shrink_m = r.Double(n["mask_shrink_m"], "camera.mask_shrink_m");
  r.Validated([cam] { cam->Validate(); });
}

void ReadDrop(const Reader& r, const YAML::Node& n, DropOptions* d) {
  r.Map(n, "drop",
        {"mode", "batch_size", "drop_gap_m", "steps_between_batches", "wall_clearance_m",
         "rest_height_tolerance"});
  if (n["mode"]) {
    d->mode = r.Choice(n["mode"], "drop.mode",
                       {std::pair{"pile", DropOptions::Mode::kPile},
                        std::pair{"layer", DropOptions::Mode::kLayer}});
  }
  if (n["batch_size"]) d->batch_size = r.Int(n["batch_size"], "drop.batch_size");
  if (n["drop_gap_m"]) d->drop_gap_m = r.Double(n["drop_gap_m"], "drop.drop_gap_m");
  if (n["steps_between_batches"]) {
    d->steps_between_batches = r.Int(n["steps_between_batches"], "drop.steps_between_batches");
  }
  if (n["wall_clearance_m"]) {
    d->wall_clearance_m = r.Double(n["wall_clearance_m"], "drop.wall_clearance_m");
  }
  if (n["rest_height_tolerance"]) {
    d->rest_height_tolerance =
        r.Double(n["rest_height_tolerance"], "drop.rest_height_tolerance");
  }
  r.Validated([d] { d->Validate(); });
}

void ReadSettle(const Reader& r, const YAML::Node& n, SettleOptions* s) {
  r.Map(n, "settle",
        {"criterion", "max_linear_speed_mps", "max_angular_speed_radps", "quiet_steps", "timeout_s",
         "escape_margin_m", "linear_damping", "angular_damping"});
  if (n["criterion"]) {
    s->criterion = r.Choice(n["criterion"], "settle.criterion",
                            {std::pair{"motion", SettleOptions::Criterion::kMotion},
                             std::pair{"speed", SettleOptions::Criterion::kSpeed}});
  }
  if (n["max_linear_speed_mps"]) {
    s->max_linear_speed_mps = r.Double(n["max_linear_speed_mps"], "settle.max_linear_speed_mps");
  }
  if (n["max_angular_speed_radps"]) {
    s->max_angular_speed_radps =
        r.Double(n["max_angular_speed_radps"], "settle.max_angular_speed_radps");
  }
  if (n["quiet_steps"]) s->quiet_steps = r.Int(n["quiet_steps"], "settle.quiet_steps");
  if (n["timeout_s"]) s->timeout_s = r.Double(n["timeout_s"], "settle.timeout_s");
  if (n["escape_margin_m"]) {
    s->escape_margin_m = r.Double(n["escape_margin_m"], "settle.escape_margin_m");
  }
  if (n["linear_damping"]) {
    s->linear_damping = r.Double(n["linear_damping"], "settle.linear_damping");
  }
  if (n["angular_damping"]) {
    s->angular_damping = r.Double(n["angular_damping"], "settle.angular_damping");
  }
  r.Validated([s] { s->Validate(); });
}

void ReadPhysics(const Reader& r, const YAML::Node& n, PhysicsOptions* p) {
  r.Map(n, "physics",
        {"time_step_s", "solver_iterations", "gravity_z_mps2", "margin_m", "separation_cache"});
  if (n["time_step_s"]) p->time_step_s = r.Double(n["time_step_s"], "physics.time_step_s");
  if (n["solver_iterations"]) {
    p->solver_iterations = r.Int(n["solver_iterations"], "physics.solver_iterations");
  }
  if (n["gravity_z_mps2"]) p->gravity_z_mps2 = r.Double(n["gravity_z_mps2"], "physics.gravity_z_mps2");
  if (n["margin_m"]) p->margin_m = r.Double(n["margin_m"], "physics.margin_m");
  if (n["separation_cache"]) {
    p->separation_cache = r.Choice<bool>(n["separation_cache"], "physics.separation_cache",
                                         {{"true", true}, {"false", false}});
  }
  r.Validated([p] { p->Validate(); });
}

}  // namespace

std::vector<std::string> BuiltinScenarioNames() { return {"table-20", "bin-45", "cosmetics"}; }

Scenario LoadScenario(const std::string& name_or_path) {
  const bool is_path = name_or_path.find('/') != std::string::npos ||
                       fs::path(name_or_path).extension() == ".yaml" ||
                       fs::path(name_or_path).extension() == ".yml";
  std::string path = name_or_path;
  if (!is_path) {
    const auto names = BuiltinScenarioNames();
    if (std::find(names.begin(), names.end(), name_or_path) == names.end()) {
      std::string list;
      for (const auto& n : names) list += (list.empty() ? "" : ", ") + n;
      throw std::invalid_argument("scenario: unknown built-in scenario '" + name_or_path +
                                  "' (built-in: " + list + "; or give a .yaml file)");
    }
    path = (fs::path(DBP_SCENARIOS_DIR) / (name_or_path + ".yaml")).string();
  }
  std::ifstream f(path, std::ios::binary);
  if (!f) throw std::invalid_argument(path + ": cannot open the scenario file");
  std::ostringstream ss;
  ss << f.rdbuf();
  const std::string base = fs::path(path).parent_path().string();
  return ParseScenario(ss.str(), path, base.empty() ? "." : base);
}

Scenario ParseScenario(const std::string& yaml_text, const std::string& source,
                       const std::string& base_dir) {
  const Reader r(source.empty() ? "scenario" : source);
  YAML::Node root;
  try {
    root = YAML::Load(yaml_text);
  } catch (const YAML::Exception& e) {
    throw std::invalid_argument(r.source() + ": not valid YAML: " + e.what());
  }
  r.Map(root, "",
        {"name", "description", "container", "objects", "draw", "camera", "drop", "settle",
         "physics", "gripper_urdf", "planner"});
  Scenario s;
  s.source = source;
  s.name = root["name"] ? r.String(root["name"], "name")
                        : fs::path(source.empty() ? "scenario" : source).stem().string();
  if (s.name.empty()) r.Fail("name", "is empty");
  if (root["description"]) s.description = r.String(root["description"], "description");
  if (root["container"]) ReadContainer(r, root["container"], &s.container);
  if (!root["objects"]) r.Fail("objects", "is missing (the object pool is required)");
  ReadObjects(r, root["objects"], base_dir, &s.objects);
  if (root["draw"]) {
    s.draw = r.Int(root["draw"], "draw");
    int pool = 0;
    for (const auto& e : s.objects) pool += e.count;
    if (s.draw < 0 || s.draw > pool) {
      r.Fail("draw", "= " + std::to_string(s.draw) + " is outside [0, " + std::to_string(pool) +
                         "] (the pool's size)");
    }
  }
  if (root["camera"]) ReadCamera(r, root["camera"], &s.camera);
  if (root["drop"]) ReadDrop(r, root["drop"], &s.drop);
  if (root["settle"]) ReadSettle(r, root["settle"], &s.settle);
  if (root["physics"]) ReadPhysics(r, root["physics"], &s.physics);
  if (root["gripper_urdf"]) {
    s.gripper_urdf = Resolve(base_dir, r.String(root["gripper_urdf"], "gripper_urdf"));
  }
  if (root["planner"]) {
    if (!root["planner"].IsMap()) r.Fail("planner", "must be a mapping of planner options");
    YAML::Emitter e;
    e << root["planner"];
    s.planner_yaml = e.c_str();
  }
  return s;
}

Scene BuildScene(const Scenario& scenario, uint64_t seed) {
  const std::string where = scenario.source.empty() ? scenario.name : scenario.source;
  std::vector<int> pool;  // entry index per copy
  for (size_t i = 0; i < scenario.objects.size(); ++i) {
    const int count = scenario.objects[i].count;
    if (count < 1 || count > 10000) {
      throw std::invalid_argument(where + ": objects[" + std::to_string(i) + "].count = " +
                                  std::to_string(count) + " is outside [1, 10000]");
    }
    pool.insert(pool.end(), count, static_cast<int>(i));
  }
  if (scenario.draw < 0 || scenario.draw > static_cast<int>(pool.size())) {
    throw std::invalid_argument(where + ": draw = " + std::to_string(scenario.draw) +
                                " is outside [0, " + std::to_string(pool.size()) + "]");
  }
  std::mt19937_64 rng(SplitMix(seed ^ 0x7363656e65ull));
  // Fisher-Yates with our own mapping: the first `n` are a uniform draw and a uniform order.
  const size_t n = scenario.draw > 0 ? static_cast<size_t>(scenario.draw) : pool.size();
  for (size_t i = 0; i < n && i + 1 < pool.size(); ++i) {
    const size_t j = i + static_cast<size_t>(Uniform(rng) * (pool.size() - i));
    std::swap(pool[i], pool[std::min(j, pool.size() - 1)]);
  }
  pool.resize(n);

  Scene scene;
  scene.name = scenario.name;
  scene.container = scenario.container;
  scene.camera = scenario.camera;
  scene.gripper_urdf = scenario.gripper_urdf;
  scene.physics = scenario.physics;
  scene.settle = scenario.settle;
  scene.drop = scenario.drop;
  std::map<int, ObjectType> loaded;
  for (int e : pool) {
    auto it = loaded.find(e);
    if (it == loaded.end()) {
      const ObjectEntry& entry = scenario.objects[e];
      const std::string field = where + ": objects[" + std::to_string(e) + "]";
      ObjectType type;
      try {
        if (!entry.type.empty()) {
          type = FindCatalogueType(entry.type, "type");
        } else if (!entry.obj_path.empty()) {
          MeshObjectOptions o;
          o.name = entry.name;
          o.mass_kg = entry.mass_kg;
          o.friction = entry.friction;
          o.hull_tolerance_m = entry.hull_tolerance_m;
          o.max_hull_vertices = entry.max_hull_vertices;
          type = LoadObjObjectType(entry.obj_path, o);
        } else if (entry.cosmetic) {
          type = CosmeticContainer(*entry.cosmetic);
        } else {
          throw std::invalid_argument("has none of type, obj, cosmetic");
        }
      } catch (const std::invalid_argument& ex) {
        throw std::invalid_argument(field + ": " + ex.what());
      }
      it = loaded.emplace(e, type).first;
    }
    scene.objects.push_back(it->second);
  }
  try {
    scene.Validate();
  } catch (const std::invalid_argument& ex) {
    throw std::invalid_argument(where + ": " + ex.what());
  }
  return scene;
}

}  // namespace dbp::sim
