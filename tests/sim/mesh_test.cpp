// Bring-your-own objects: the OBJ reader and meshes as convex-hull compounds in the world.
#include "dbp/sim/mesh.h"

#include <algorithm>
#include <cmath>
#include <fstream>

#include <gtest/gtest.h>

#include "dbp/sim/world.h"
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

// A cube of side s [m] centred at (cx, cy, cz) as OBJ text with quad faces; vertex indices start
// at `base` + 1.
std::string CubeObj(double s, double cx, double cy, double cz, int base) {
  std::string out;
  for (int i = 0; i < 8; ++i) {
    out += "v " + std::to_string(cx + ((i & 1) ? s / 2 : -s / 2)) + " " +
           std::to_string(cy + ((i & 2) ? s / 2 : -s / 2)) + " " +
           std::to_string(cz + ((i & 4) ? s / 2 : -s / 2)) + "\n";
  }
  const int f[6][4] = {{1, 3, 4, 2}, {5, 6, 8, 7}, {1, 2, 6, 5},
                       {3, 7, 8, 4}, {1, 5, 7, 3}, {2, 4, 8, 6}};
  for (const auto& q : f) {
    out += "f";
    for (int k : q) out += " " + std::to_string(base + k) + "/1/1";
    out += "\n";
  }
  return out;
}

TEST(MeshTest, ParsesPartsPolygonsAndIndexForms) {
  const std::string text =
      "# two parts\r\n"
      "mtllib missing.mtl\n"
      "o body\n" +
      CubeObj(0.05, 0, 0, 0, 0) +
      "usemtl nothing\n"
      "vt 0 0\nvn 0 0 1\ns off\n"
      "g cap\n"
      "v 0 0 0.03\nv 0.01 0 0.03\nv 0 0.01 0.03\nv 0 0 0.05\n"
      "f -4 -3 -2\n"        // negative indices: the last four vertices
      "f 9//1 10//1 12//1\n" // v//vn
      "f 10 11 12\n";
  const Mesh mesh = ParseObj(text, "two.obj");
  ASSERT_EQ(mesh.parts.size(), 2u);
  EXPECT_EQ(mesh.parts[0].name, "body");
  EXPECT_EQ(mesh.parts[0].vertices_m.size(), 8u);
  EXPECT_EQ(mesh.parts[0].face_count, 6);
  EXPECT_EQ(mesh.parts[1].name, "cap");
  EXPECT_EQ(mesh.parts[1].vertices_m.size(), 4u);
  EXPECT_EQ(mesh.parts[1].face_count, 3);
  EXPECT_TRUE(mesh.parts[1].vertices_m.back().isApprox(Eigen::Vector3d(0, 0, 0.05)));
}

TEST(MeshTest, FacesBeforeAnyGroupFormAPart) {
  const Mesh mesh = ParseObj(CubeObj(0.02, 0, 0, 0, 0), "cube.obj");
  ASSERT_EQ(mesh.parts.size(), 1u);
  EXPECT_EQ(mesh.parts[0].name, "default");
  // Groups without faces are dropped.
  const Mesh grouped = ParseObj("g empty\n" + CubeObj(0.02, 0, 0, 0, 0) + "g trailing\n", "g.obj");
  ASSERT_EQ(grouped.parts.size(), 1u);
  EXPECT_EQ(grouped.parts[0].name, "empty");
}

TEST(MeshTest, BadFilesNameTheLineAndTheProblem) {
  EXPECT_THROWS_NAMING(ParseObj("v 0 0 zero\n", "a.obj"), "a.obj:1: bad coordinate 'zero'");
  EXPECT_THROWS_NAMING(ParseObj("v 0 0\n", "a.obj"), "a.obj:1: a vertex needs 3 coordinates");
  EXPECT_THROWS_NAMING(ParseObj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", "b.obj"),
                       "b.obj:4: face corner '4' refers to a vertex outside 1..3");
  EXPECT_THROWS_NAMING(ParseObj("v 0 0 0\nv 1 0 0\nf 1 2\n", "c.obj"),
                       "c.obj:3: a face needs at least 3 corners, got 2");
  EXPECT_THROWS_NAMING(ParseObj("v 0 0 0\nf 0 1 1\n", "d.obj"), "d.obj:2: bad face corner '0'");
  EXPECT_THROWS_NAMING(ParseObj("v 0 0 0\nv 1 0 0\nv 0 1 0\n", "e.obj"), "e.obj: no faces");
  EXPECT_THROWS_NAMING(ParseObj("v 1e999 0 0\n", "f.obj"), "f.obj:1: bad coordinate");
  EXPECT_THROWS_NAMING(LoadObj("/nonexistent/x.obj"), "/nonexistent/x.obj: cannot open");
}

TEST(MeshTest, MeshesBecomeConvexHullParts) {
  const Mesh mesh = ParseObj("o a\n" + CubeObj(40, 0, 0, 0, 0) + "o b\n" +
                                 CubeObj(20, 30, 0, 0, 8),
                             "mm.obj");
  MeshObjectOptions o;
  o.name = "two_cubes";
  o.mass_kg = 0.3;
  o.scale = 0.001;  // the file is in millimetres
  const ObjectType type = MeshToObjectType(mesh, o);
  EXPECT_EQ(type.name, "two_cubes");
  ASSERT_EQ(type.parts.size(), 2u);
  EXPECT_EQ(type.parts[0].kind, PartKind::kConvexHull);
  EXPECT_NEAR(type.parts[0].Volume(), 0.04 * 0.04 * 0.04, 1e-12);
  EXPECT_NEAR(type.parts[1].Volume(), 0.02 * 0.02 * 0.02, 1e-12);
  EXPECT_TRUE(type.Bounds().max().isApprox(Eigen::Vector3d(0.04, 0.02, 0.02), 1e-9));

  o.mass_kg = 0.0;
  EXPECT_THROWS_NAMING(MeshToObjectType(mesh, o), "mass_kg = 0");
  o.mass_kg = 0.1;
  o.scale = -1;
  EXPECT_THROWS_NAMING(MeshToObjectType(mesh, o), "scale = -1");
  const Mesh flat = ParseObj("o sheet\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n", "f.obj");
  o.scale = 1.0;
  EXPECT_THROWS_NAMING(MeshToObjectType(flat, o), "part 'sheet'");
  const Mesh few = ParseObj("o tri\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "t.obj");
  EXPECT_THROWS_NAMING(MeshToObjectType(few, o), "3 distinct vertices");
}

// Points on an ellipsoid (semi-axes a, b, c [m]), rings x sides of them.
std::vector<Eigen::Vector3d> EllipsoidPoints(double a, double b, double c, int rings, int sides) {
  std::vector<Eigen::Vector3d> pts;
  for (int k = 0; k <= rings; ++k) {
    const double polar = M_PI * k / rings;
    for (int i = 0; i < (k == 0 || k == rings ? 1 : sides); ++i) {
      const double t = 2 * M_PI * i / sides;
      pts.emplace_back(a * std::sin(polar) * std::cos(t), b * std::sin(polar) * std::sin(t),
                       c * std::cos(polar));
    }
  }
  return pts;
}

// The largest distance of any of `points` outside the face planes of the hull of `kept`.
double DistanceOutside(const std::vector<Eigen::Vector3d>& points,
                       const std::vector<Eigen::Vector3d>& kept) {
  const TriangleMesh hull = ConvexHull(kept);
  double worst = 0.0;
  for (const Eigen::Vector3d& p : points) {
    for (const Eigen::Vector3i& t : hull.triangles) {
      const Eigen::Vector3d& a = hull.vertices_m[t[0]];
      const Eigen::Vector3d n =
          (hull.vertices_m[t[1]] - a).cross(hull.vertices_m[t[2]] - a).normalized();
      worst = std::max(worst, n.dot(p - a));
    }
  }
  return worst;
}

TEST(MeshTest, SimplifiedHullsKeepInputVerticesWithinTheTolerance) {
  const auto pts = EllipsoidPoints(0.07, 0.03, 0.035, 24, 32);  // 738 points, all on the hull
  for (double tol : {0.0005, 0.001, 0.002}) {
    const SimplifiedHull h = SimplifyHull(pts, 1000, tol);
    EXPECT_EQ(h.hull_vertices, static_cast<int>(pts.size()));
    EXPECT_LT(h.points_m.size(), pts.size() / 2) << tol;
    EXPECT_LE(h.max_error_m, tol);
    EXPECT_NEAR(h.max_error_m, DistanceOutside(pts, h.points_m), 1e-12);
    for (const Eigen::Vector3d& k : h.points_m) {  // vertices of the input, nothing new
      EXPECT_NE(std::find(pts.begin(), pts.end(), k), pts.end());
    }
  }
  // A finer tolerance keeps more.
  EXPECT_GT(SimplifyHull(pts, 1000, 0.0005).points_m.size(),
            SimplifyHull(pts, 1000, 0.002).points_m.size());
  // The cap wins over the tolerance, and the error says what it cost.
  const SimplifiedHull capped = SimplifyHull(pts, 8, 0.0001);
  EXPECT_EQ(capped.points_m.size(), 8u);
  EXPECT_GT(capped.max_error_m, 0.005);
  EXPECT_NEAR(capped.max_error_m, DistanceOutside(pts, capped.points_m), 1e-12);
  // Tolerance 0 and room for every vertex: the hull itself.
  EXPECT_EQ(SimplifyHull(pts, 1000, 0.0).points_m.size(), pts.size());
  EXPECT_EQ(SimplifyHull(pts, 1000, 0.0).max_error_m, 0.0);
  EXPECT_THROWS_NAMING(SimplifyHull(pts, 3), "max_vertices = 3");
  EXPECT_THROWS_NAMING(SimplifyHull(pts, 8, -1.0), "tolerance_m = -1");
  EXPECT_THROWS_NAMING(SimplifyHull({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}}, 8, 0.001),
                       "convex hull");
}

TEST(MeshTest, APartOfManyVerticesLoadsSimplifiedAndSaysSo) {
  // 250,000 vertices on a 60 mm ball, the size of a fine scan.
  const auto pts = EllipsoidPoints(0.03, 0.03, 0.03, 500, 500);
  Mesh mesh;
  mesh.parts.push_back({"scan", pts, 1});
  MeshObjectOptions o;
  o.name = "scan";
  o.mass_kg = 0.05;
  const ObjectType type = MeshToObjectType(mesh, o);
  ASSERT_EQ(type.parts.size(), 1u);
  EXPECT_LE(type.parts[0].points_m.size(), 256u);
  EXPECT_NE(type.description.find("1 hull(s) simplified from "), std::string::npos)
      << type.description;
  EXPECT_NEAR(type.parts[0].Volume(), 4.0 / 3.0 * M_PI * 0.03 * 0.03 * 0.03, 0.1 * 1.13e-4);
  o.max_hull_vertices = 4;
  EXPECT_THROWS_NAMING(MeshToObjectType(mesh, o), "max_hull_vertices = 4");
  o.max_hull_vertices = 256;
  o.hull_tolerance_m = 0.02;
  EXPECT_THROWS_NAMING(MeshToObjectType(mesh, o), "hull_tolerance_m = 0.02");
}

TEST(MeshTest, DegenerateHullPartsAreRejectedByName) {
  ObjectType t;
  t.name = "flat";
  ShapePart part;
  part.kind = PartKind::kConvexHull;
  part.points_m = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}, {0.5, 0.5, 0}};
  t.parts = {part};
  EXPECT_THROWS_NAMING(t.Validate(), "object type 'flat': parts[0].points_m");
  Scene scene;
  scene.objects = {t};
  EXPECT_THROWS_NAMING(World{scene}, "scene.objects[0]");
}

TEST(MeshTest, LoadedObjectRestsAndRendersWhereTheFilePutsIt) {
  const auto dir = test::TempDir("mesh_test");
  const std::string path = (dir / "crate.obj").string();
  {
    std::ofstream f(path);
    // An L: a 60 mm cube and a 30 mm cube beside it, both on z = 0 in the file.
    f << "mtllib crate.mtl\no big\n" << CubeObj(0.06, 0, 0, 0.03, 0) << "o small\n"
      << CubeObj(0.03, 0.045, 0, 0.015, 8);
  }
  MeshObjectOptions o;
  o.mass_kg = 0.2;
  const ObjectType type = LoadObjObjectType(path, o);
  EXPECT_EQ(type.name, "crate");

  Scene scene;
  scene.objects = {type};
  scene.camera.intrinsics = test::TestIntrinsics(160, 120);
  scene.camera.intrinsics.fx = scene.camera.intrinsics.fy = 615.0 / 4;
  World world(scene);
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = Eigen::Vector3d(0.0, 0.0, 0.005);
  world.PlaceObject(1, X);
  EXPECT_TRUE(world.Settle().settled);
  // The file's z = 0 ends on the floor: the hulls were shrunk by the margin Bullet adds back.
  EXPECT_NEAR(world.ObjectPose(1).translation().z(), 0.0, 3e-4);
  EXPECT_GT(world.ObjectPose(1).linear()(2, 2), 0.9999);
  // Both paths see the big cube's top at 0.85 - 0.06 m.
  const Frame fast = world.Render();
  const Frame ref = RenderWithBullet(world, scene.camera);
  const int u = 80, v = 60;  // over the big cube
  EXPECT_EQ(fast.ids.at<uint16_t>(v, u), 1);
  EXPECT_EQ(ref.ids.at<uint16_t>(v, u), 1);
  EXPECT_NEAR(fast.depth_m.at<float>(v, u), 0.79, 4e-4);
  EXPECT_NEAR(ref.depth_m.at<float>(v, u), 0.79, 4e-4);
}

}  // namespace
}  // namespace dbp::sim
