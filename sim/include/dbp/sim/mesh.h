// Bring your own objects: Wavefront OBJ meshes as object types.
//
// Supported: `v x y z [w]` vertices, `f` faces with any number of corners (v, v/vt, v//vn, v/vt/vn;
// negative indices count from the end), `o` and `g` starting a new part. Everything else (vt, vn,
// mtllib, usemtl, s, l, p, comments) is ignored, so missing material files do not matter.
// Coordinates are metres. Each `o`/`g` part becomes one convex hull (of the vertices its faces
// use) of a compound shape; faces before the first `o`/`g` form a part of their own. The object
// frame is the file's frame.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "dbp/sim/catalogue.h"

namespace dbp::sim {

/// One part of a mesh: a name and the vertices its faces use [m].
struct MeshPart {
  std::string name;
  std::vector<Eigen::Vector3d> vertices_m;
  int face_count = 0;  ///< faces of the part (polygons count once)
};

/// A parsed OBJ file.
struct Mesh {
  std::vector<MeshPart> parts;  ///< parts that have at least one face, in file order
};

/// Parses OBJ text; `source` names it in messages. Throws std::invalid_argument naming the source,
/// the line number and what is wrong (a bad number, an index out of range, a face with fewer than
/// 3 corners, no faces at all, non-finite coordinates).
Mesh ParseObj(const std::string& text, const std::string& source);

/// Reads and parses an OBJ file. Throws std::invalid_argument if unreadable or invalid.
Mesh LoadObj(const std::string& path);

/// Options for turning a mesh into an object type.
struct MeshObjectOptions {
  /// Type name; empty = "mesh".
  std::string name;
  /// Total mass [kg], finite and > 0 (spread over the parts by hull volume). No default that fits
  /// every mesh: 0 is rejected so that the caller states it.
  double mass_kg = 0.0;
  /// Friction coefficient, in [0, 10]. Default 0.6.
  double friction = 0.6;
  /// Uniform scale applied to the coordinates (e.g. 0.001 for a file in millimetres), finite > 0.
  double scale = 1.0;
  /// A part's convex hull keeps only the vertices it needs to stay within this distance [m] of
  /// the full hull, in [0, 0.01] (0 keeps every vertex, up to max_hull_vertices): SimplifyHull,
  /// said in the type's description. Bullet's support search visits every vertex of a hull at
  /// every step of GJK, so a hull's cost in every contact grows with its vertices. Default 0.001 m:
  /// the collision margin and the camera's 1 mm agreement with Bullet (docs/performance.md has what
  /// it saves on the mesh-bin benchmark).
  double hull_tolerance_m = 0.001;
  /// Most vertices a part's hull keeps, whatever the tolerance, in [8, 1000000]. Default 256: a
  /// scanned part of millions of vertices still costs a bounded time per contact.
  int max_hull_vertices = 256;
};

/// A convex hull cut down to some of its vertices.
struct SimplifiedHull {
  std::vector<Eigen::Vector3d> points_m;  ///< the vertices kept [m]
  int hull_vertices = 0;                  ///< vertices of the full hull
  /// The largest distance by which a dropped vertex lies outside the face planes of the kept
  /// hull [m] (0 when nothing was dropped): how far the simplified surface is inside the full one.
  double max_error_m = 0.0;
};

/// The convex hull of `points` with at most max_vertices (>= 4) of its vertices: the four of a
/// large tetrahedron first, then, one at a time, the vertex farthest outside the hull of those
/// kept so far, until max_vertices are kept or no vertex lies more than tolerance_m (>= 0) outside.
/// Deterministic. Throws std::invalid_argument if the points span no volume, max_vertices < 4 or
/// the tolerance is negative or not finite.
SimplifiedHull SimplifyHull(const std::vector<Eigen::Vector3d>& points, int max_vertices,
                            double tolerance_m = 0.0);

/// An object type with one convex-hull part per mesh part (each simplified by SimplifyHull to the
/// options' tolerance and vertex cap, said in the description). Throws std::invalid_argument if a
/// part is degenerate (flat or fewer than 4 distinct vertices: named in the message) or the options
/// are invalid.
ObjectType MeshToObjectType(const Mesh& mesh, const MeshObjectOptions& options);

/// LoadObj + MeshToObjectType; the default name is the file's stem.
ObjectType LoadObjObjectType(const std::string& path, MeshObjectOptions options);

}  // namespace dbp::sim
