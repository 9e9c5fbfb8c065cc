// Scenarios: the built-in files, the YAML reader's errors, seeded scenes, and end-to-end
// determinism (same seed -> same depth bytes and id image).
#include "dbp/sim/scenario.h"

#include <cstring>
#include <fstream>
#include <map>
#include <set>

#include <gtest/gtest.h>

#include "fixture.h"

namespace dbp::sim {
namespace {

#define EXPECT_THROWS_NAMING(stmt, text)                                         \
  do {                                                                           \
    try {                                                                        \
      stmt;                                                                      \
      ADD_FAILURE() << "no exception from " #stmt;                               \
    } catch (const std::invalid_argument& e) {                                   \
      EXPECT_NE(std::string(e.what()).find(text), std::string::npos) << e.what(); \
    }                                                                            \
  } while (0)

std::vector<std::string> Names(const Scene& scene) {
  std::vector<std::string> out;
  for (const auto& o : scene.objects) out.push_back(o.name);
  return out;
}

TEST(CatalogueTest, HasTwentyValidYcbTypes) {
  const auto& cat = Catalogue();
  EXPECT_GE(cat.size(), 20u);
  std::set<std::string> names;
  for (const auto& t : cat) {
    EXPECT_NO_THROW(t.Validate()) << t.name;
    EXPECT_TRUE(names.insert(t.name).second) << "duplicate " << t.name;
    EXPECT_NE(t.description.find("YCB"), std::string::npos) << t.name;
  }
  // Spot checks against the YCB table (Calli et al. 2015): outer size [m] and mass [kg].
  auto size = [](const std::string& name) -> Eigen::Vector3d {
    return FindCatalogueType(name).Bounds().sizes();
  };
  EXPECT_TRUE(size("cracker_box").isApprox(Eigen::Vector3d(0.060, 0.158, 0.210), 1e-9));
  EXPECT_NEAR(size("tomato_soup_can").z(), 0.101, 1e-9);
  EXPECT_NEAR(size("tomato_soup_can").x(), 0.066, 0.001);  // a tessellated circle
  EXPECT_NEAR(size("mustard_bottle").z(), 0.175, 1e-9);
  EXPECT_NEAR(size("flat_screwdriver").z(), 0.215, 1e-9);
  EXPECT_NEAR(size("pear").z(), 0.100, 0.001);
  EXPECT_NEAR(FindCatalogueType("tomato_soup_can").mass_kg, 0.349, 1e-12);
  EXPECT_NEAR(FindCatalogueType("wood_block").mass_kg, 0.729, 1e-12);
  EXPECT_THROWS_NAMING(FindCatalogueType("teapot", "objects[3].type"), "objects[3].type");
  EXPECT_THROWS_NAMING(FindCatalogueType("teapot"), "'teapot'");
}

TEST(CatalogueTest, CosmeticContainerFollowsItsOptions) {
  CosmeticOptions o;
  const ObjectType bottle = CosmeticContainer(o);
  EXPECT_EQ(bottle.parts.size(), 2u);
  EXPECT_NEAR(bottle.Bounds().sizes().z(), 0.10, 1e-9);
  EXPECT_NEAR(bottle.Bounds().sizes().x(), 0.04, 0.001);
  o.shape = CosmeticShape::kCylinder;
  o.diameter_m = 0.05;
  o.height_m = 0.07;
  const ObjectType jar = CosmeticContainer(o);
  EXPECT_EQ(jar.parts.size(), 1u);
  EXPECT_NEAR(jar.Bounds().sizes().z(), 0.07, 1e-9);
  o.diameter_m = 0.5;
  EXPECT_THROWS_NAMING(CosmeticContainer(o), "cosmetic.diameter_m = 0.5");
}

TEST(CatalogueTest, TessellationStaysWithinItsTolerance) {
  // Every vertex of a sphere's and a cylinder's tessellation is within the tolerance of the true
  // surface, on the outside.
  for (const char* name : {"apple", "tomato_soup_can"}) {
    const ObjectType& t = FindCatalogueType(name);
    const double r = t.parts[0].size_m.x() / 2;
    const TriangleMesh m = Triangulate(t);
    for (const auto& v : m.vertices_m) {
      const double radial = t.parts[0].kind == PartKind::kSphere ? v.norm() : v.head<2>().norm();
      if (radial < 1e-9) continue;  // cap centres
      EXPECT_GE(radial, r - 1e-12) << name;
      EXPECT_LE(radial, r + kTessellationErrorM) << name;
    }
  }
}

TEST(ScenarioTest, BuiltinsLoadAndMatchThePaper) {
  EXPECT_EQ(BuiltinScenarioNames(), (std::vector<std::string>{"table-20", "bin-45", "cosmetics"}));
  const Scenario table = LoadScenario("table-20");
  EXPECT_EQ(table.container.kind, ContainerSpec::Kind::kTable);
  EXPECT_EQ(table.drop.mode, DropOptions::Mode::kLayer);
  EXPECT_EQ(BuildScene(table, 1).objects.size(), 20u);
  EXPECT_NE(table.description.find("2D clutter"), std::string::npos);

  const Scenario bin = LoadScenario("bin-45");
  EXPECT_TRUE(bin.container.inner_size_m.isApprox(Eigen::Vector3d(0.48, 0.39, 0.25)));
  const Scene bin_scene = BuildScene(bin, 1);
  EXPECT_EQ(bin_scene.objects.size(), 45u);
  std::map<std::string, int> counts;
  for (const auto& n : Names(bin_scene)) ++counts[n];
  EXPECT_EQ(counts.size(), 21u);  // every type of the pool (fixtures/scenarios/bin-45.yaml)
  for (const auto& [name, count] : counts) EXPECT_LE(count, 3) << name;
  EXPECT_NE(bin.planner_yaml.find("keep_fraction: 0.1"), std::string::npos) << bin.planner_yaml;

  const Scenario cosmetics = LoadScenario("cosmetics");
  EXPECT_TRUE(cosmetics.container.inner_size_m.isApprox(Eigen::Vector3d(0.45, 0.33, 0.26)));
  const Scene cos_scene = BuildScene(cosmetics, 1);
  EXPECT_GE(cos_scene.objects.size(), 40u);
  for (const auto& n : Names(cos_scene)) EXPECT_EQ(n, "cosmetic");
  EXPECT_NE(cosmetics.planner_yaml.find("fixed_width_m"), std::string::npos);
}

TEST(ScenarioTest, SeedsDrawDifferentButReproducibleScenes) {
  const Scenario table = LoadScenario("table-20");
  EXPECT_EQ(Names(BuildScene(table, 4)), Names(BuildScene(table, 4)));
  EXPECT_NE(Names(BuildScene(table, 4)), Names(BuildScene(table, 5)));
  // Without `draw`, every copy is used: only the order changes.
  const Scenario cosmetics = LoadScenario("cosmetics");
  EXPECT_EQ(BuildScene(cosmetics, 1).objects.size(), BuildScene(cosmetics, 2).objects.size());
}

TEST(ScenarioTest, NonScalarKeyIsRefusedByName) {
  // A flow sequence used as a key (found by fuzzing): an error naming the key, not yaml-cpp's own.
  EXPECT_THROWS_NAMING(ParseScenario("{[1, 2]: 3, objects: [{type: apple}]}\n", "s.yaml", "."),
                       "s.yaml: (top level) has a key [1, 2] that is not a plain name");
  EXPECT_THROWS_NAMING(
      ParseScenario("objects: [{type: apple}]\ncontainer: {{a: 1}: 2}\n", "s.yaml", "."),
      "s.yaml: container has a key");
}

TEST(ScenarioTest, BadFilesNameTheKeyAndTheValue) {
  const std::string ok = "objects: [{type: apple}]\n";
  EXPECT_NO_THROW(ParseScenario(ok, "s.yaml", "."));
  const Scenario speed =
      ParseScenario(ok + "settle: {criterion: speed, linear_damping: 0.1, angular_damping: 0.2}\n",
                    "s.yaml", ".");
  EXPECT_EQ(speed.settle.criterion, SettleOptions::Criterion::kSpeed);
  EXPECT_DOUBLE_EQ(speed.settle.linear_damping, 0.1);
  EXPECT_DOUBLE_EQ(speed.settle.angular_damping, 0.2);
  EXPECT_EQ(ParseScenario(ok, "s.yaml", ".").settle.criterion, SettleOptions::Criterion::kMotion);
  EXPECT_THROWS_NAMING(ParseScenario(ok + "colour: red\n", "s.yaml", "."),
                       "s.yaml: colour is not a known key");
  EXPECT_THROWS_NAMING(ParseScenario("objects: [{type: teapot}]\n", "s.yaml", "."),
                       "objects[0].type: unknown object type 'teapot'");
  EXPECT_THROWS_NAMING(ParseScenario("{}", "s.yaml", "."), "objects is missing");
  EXPECT_THROWS_NAMING(ParseScenario(ok + "container: {inner_size_m: [0.4, 0.3]}\n", "s.yaml", "."),
                       "container.inner_size_m");
  EXPECT_THROWS_NAMING(ParseScenario(ok + "container: {wall_thickness_m: 0.5}\n", "s.yaml", "."),
                       "container.wall_thickness_m = 0.5");
  EXPECT_THROWS_NAMING(ParseScenario(ok + "draw: 3\n", "s.yaml", "."), "draw = 3 is outside");
  EXPECT_THROWS_NAMING(ParseScenario("objects: [{obj: a.obj}]\n", "s.yaml", "."),
                       "objects[0].mass_kg is required");
  EXPECT_THROWS_NAMING(ParseScenario("objects: [{type: apple, obj: a.obj}]\n", "s.yaml", "."),
                       "exactly one of");
  EXPECT_THROWS_NAMING(ParseScenario("objects: [{type: apple, count: 0}]\n", "s.yaml", "."),
                       "objects[0].count = 0");
  EXPECT_THROWS_NAMING(
      ParseScenario("objects: [{obj: a.obj, mass_kg: 0.1, hull_tolerance_m: 0.5}]\n", "s.yaml",
                    "."),
      "objects[0].hull_tolerance_m = '0.5' is outside [0, 0.01]");
  EXPECT_THROWS_NAMING(
      ParseScenario("objects: [{obj: a.obj, mass_kg: 0.1, max_hull_vertices: 2}]\n", "s.yaml", "."),
      "objects[0].max_hull_vertices = 2 is outside [8, 1000000]");
  EXPECT_THROWS_NAMING(
      ParseScenario("objects: [{type: apple, max_hull_vertices: 64}]\n", "s.yaml", "."),
      "apply to obj entries only");
  EXPECT_THROWS_NAMING(ParseScenario(ok + "camera: {height_m: 0.8, eye_m: [0, 0, 1]}\n", "s.yaml",
                                     "."),
                       "either height_m");
  EXPECT_THROWS_NAMING(ParseScenario(ok + "camera: {fx: -5}\n", "s.yaml", "."), "fx");
  EXPECT_THROWS_NAMING(ParseScenario(ok + "settle: {timeout_s: abc}\n", "s.yaml", "."),
                       "settle.timeout_s = 'abc' is not a finite number");
  EXPECT_THROWS_NAMING(ParseScenario(ok + "drop: {mode: rain}\n", "s.yaml", "."),
                       "drop.mode = 'rain'");
  EXPECT_THROWS_NAMING(ParseScenario(ok + "settle: {criterion: still}\n", "s.yaml", "."),
                       "settle.criterion = 'still' is not one of: motion, speed");
  EXPECT_THROWS_NAMING(ParseScenario(ok + "settle: {linear_damping: 2}\n", "s.yaml", "."),
                       "settle.linear_damping");
  EXPECT_THROWS_NAMING(ParseScenario(ok + "drop: {rest_height_tolerance: -1}\n", "s.yaml", "."),
                       "drop.rest_height_tolerance");
  EXPECT_THROWS_NAMING(ParseScenario("objects: [{type: apple]\n", "s.yaml", "."), "not valid YAML");
  EXPECT_THROWS_NAMING(LoadScenario("bin-46"), "unknown built-in scenario 'bin-46'");
  EXPECT_THROWS_NAMING(LoadScenario("/nonexistent/x.yaml"), "/nonexistent/x.yaml: cannot open");
}

// The paper's 2D clutter is one layer of objects lying on the table: the long cans and the
// screwdriver lie on their sides and the sponge lies flat; every stable rest (tolerance 100), as
// before the option, stands some of them on end.
TEST(ScenarioTest, TheTableLayerLaysLongObjectsDown) {
  const Scenario table = LoadScenario("table-20");
  EXPECT_DOUBLE_EQ(table.drop.rest_height_tolerance, 0.1);
  const auto standing = [&](double tolerance) {
    int up = 0, seen = 0;
    for (uint64_t seed = 1; seed <= 5; ++seed) {
      Scene scene = BuildScene(table, seed);
      scene.drop.rest_height_tolerance = tolerance;
      World world(scene);
      world.Populate(seed);
      for (int id = 1; id <= static_cast<int>(scene.objects.size()); ++id) {
        const std::string& name = scene.objects[id - 1].name;
        if (!world.IsPresent(id)) continue;
        // The shape's z axis: the cylinders' axis and the sponge's thickness.
        const double up_z = std::abs(world.ObjectPose(id).linear()(2, 2));
        if (name == "chips_can" || name == "tomato_soup_can" || name == "flat_screwdriver" ||
            name == "large_marker") {
          ++seen;
          if (up_z > 0.9) ++up;
        }
        if (name == "sponge" && tolerance < 1.0) {
          EXPECT_GT(up_z, 0.9) << "seed " << seed;
        }
      }
    }
    EXPECT_GT(seen, 10);
    return up;
  };
  EXPECT_EQ(standing(0.1), 0);
  EXPECT_GT(standing(100.0), 3);
}

TEST(ScenarioTest, FileMayNameCatalogueTypesAndObjMeshes) {
  const auto dir = test::TempDir("scenario_test_obj");
  {
    std::ofstream obj(dir / "wedge.obj");
    obj << "o wedge\nv 0 0 0\nv 0.05 0 0\nv 0 0.05 0\nv 0 0 0.04\nv 0.05 0 0.04\nv 0 0.05 0.04\n"
           "f 1 2 3\nf 4 5 6\nf 1 2 5 4\nf 1 3 6 4\nf 2 3 6 5\n";
    std::ofstream yaml(dir / "mine.yaml");
    yaml << "name: mine\n"
            "container: {kind: box, inner_size_m: [0.3, 0.2, 0.1]}\n"
            "objects:\n"
            "  - {type: tuna_fish_can, count: 2}\n"
            "  - {obj: wedge.obj, mass_kg: 0.05, name: wedge}\n"
            "camera: {height_m: 0.6, width: 320, height: 240, fx: 307.5, fy: 307.5}\n"
            "drop: {batch_size: 3}\n";
  }
  const Scenario s = LoadScenario((dir / "mine.yaml").string());
  EXPECT_EQ(s.name, "mine");
  EXPECT_EQ(s.objects[1].obj_path, (dir / "wedge.obj").lexically_normal().string());
  EXPECT_DOUBLE_EQ(s.camera.intrinsics.cx, 159.5);
  const Scene scene = BuildScene(s, 3);
  ASSERT_EQ(scene.objects.size(), 3u);
  int wedges = 0;
  for (const auto& o : scene.objects) {
    if (o.name != "wedge") continue;
    ++wedges;
    ASSERT_EQ(o.parts.size(), 1u);
    EXPECT_EQ(o.parts[0].kind, PartKind::kConvexHull);
    EXPECT_NEAR(o.parts[0].Volume(), 0.05 * 0.05 / 2 * 0.04, 1e-12);
  }
  EXPECT_EQ(wedges, 1);
  // A missing mesh is reported with the entry.
  std::ofstream(dir / "broken.yaml") << "objects: [{obj: nothere.obj, mass_kg: 0.1}]\n";
  EXPECT_THROWS_NAMING(BuildScene(LoadScenario((dir / "broken.yaml").string()), 1), "objects[0]");
}

// The physics benchmark of multi-hull meshes (docs/performance.md): 26 objects of 1 to 34 convex
// parts, the parts' hulls cut to what a millimetre needs.
TEST(ScenarioTest, TheMeshBenchmarkLoadsItsMultiHullMeshes) {
  const Scenario s = LoadScenario((test::FixturesDir() / "scenarios" / "mesh-bin.yaml").string());
  EXPECT_EQ(s.name, "mesh-bin");
  const Scene scene = BuildScene(s, 1);
  ASSERT_EQ(scene.objects.size(), 26u);
  std::map<std::string, size_t> parts;
  int simplified = 0;
  for (const ObjectType& o : scene.objects) {
    parts[o.name] = o.parts.size();
    if (o.description.find("simplified") != std::string::npos) ++simplified;
    for (const ShapePart& p : o.parts) EXPECT_LE(p.points_m.size(), 256u) << o.name;
  }
  EXPECT_EQ(parts.size(), 9u);
  EXPECT_EQ(parts["strawberry"], 1u);
  EXPECT_EQ(parts["chain"], 34u);
  EXPECT_EQ(parts["mug"], 22u);
  EXPECT_GT(simplified, 0);
}

// Populate and render a seeded scene.
Frame PopulateAndRender(const Scenario& scenario, uint64_t seed, PopulateReport* report) {
  World world(BuildScene(scenario, seed));
  *report = world.Populate(seed);
  return world.Render();
}

bool SameBytes(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() &&
         std::memcmp(a.data, b.data, a.total() * a.elemSize()) == 0;
}

TEST(ScenarioTest, SameSeedGivesIdenticalFramesAndOtherSeedsDiffer) {
  Scenario s = ParseScenario(
      "name: small\n"
      "container: {inner_size_m: [0.3, 0.24, 0.15]}\n"
      "objects: [{type: sugar_box}, {type: apple}, {type: tuna_fish_can}, {type: banana},\n"
      "          {type: gelatin_box}, {type: pear}, {type: large_marker}, {type: golf_ball}]\n"
      "draw: 6\n"
      "camera: {height_m: 0.6, width: 320, height: 240, fx: 307.5, fy: 307.5}\n",
      "small", ".");
  PopulateReport r1, r2, r3;
  const Frame a = PopulateAndRender(s, 21, &r1);
  const Frame b = PopulateAndRender(s, 21, &r2);
  const Frame c = PopulateAndRender(s, 22, &r3);
  EXPECT_TRUE(SameBytes(a.depth_m, b.depth_m));
  EXPECT_TRUE(SameBytes(a.ids, b.ids));
  EXPECT_TRUE(SameBytes(a.mask, b.mask));
  EXPECT_EQ(r1.settle.steps, r2.settle.steps);
  EXPECT_EQ(r1.settle.removed_ids, r2.settle.removed_ids);
  EXPECT_FALSE(SameBytes(a.depth_m, c.depth_m));
  EXPECT_FALSE(SameBytes(a.ids, c.ids));
}

TEST(ScenarioTest, FullBinSettlesWithEverythingInsideOrCounted) {
  const Scenario bin = LoadScenario("bin-45");
  World world(BuildScene(bin, 1));
  const PopulateReport r = world.Populate(1);
  EXPECT_EQ(r.dropped, 45);
  EXPECT_TRUE(r.settle.settled);
  EXPECT_LE(r.settle.removed_ids.size(), 3u);  // a few may bounce over the rim
  const std::set<int> removed(r.settle.removed_ids.begin(), r.settle.removed_ids.end());
  for (int id = 1; id <= 45; ++id) {
    EXPECT_EQ(world.IsPresent(id), removed.count(id) == 0) << id;
    if (!world.IsPresent(id)) continue;
    const Eigen::Vector3d p = world.ObjectPose(id).translation();
    EXPECT_LE(std::abs(p.x()), 0.24) << id;
    EXPECT_LE(std::abs(p.y()), 0.195) << id;
    EXPECT_GT(p.z(), 0.0) << id;
  }
  // Seen from above, the objects cover most of the floor.
  const Frame f = world.Render();
  const int inside = cv::countNonZero(f.mask);
  const int objects = cv::countNonZero(f.mask & (f.ids > 0));
  EXPECT_GT(objects, 0.6 * inside);
}

}  // namespace
}  // namespace dbp::sim
