#include "dbp/sim/mesh.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <stdexcept>

namespace dbp::sim {
namespace {

std::string Num(double v) {
  std::ostringstream os;
  os.precision(10);
  os << v;
  return os.str();
}

[[noreturn]] void Fail(const std::string& source, int line, const std::string& what) {
  throw std::invalid_argument(source + ":" + std::to_string(line) + ": " + what);
}

double ParseDouble(const std::string& token, const std::string& source, int line) {
  const char* begin = token.c_str();
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(begin, &end);
  if (end == begin || *end != '\0' || errno == ERANGE || !std::isfinite(v)) {
    Fail(source, line, "bad coordinate '" + token + "'");
  }
  return v;
}

long ParseIndex(const std::string& corner, const std::string& source, int line) {
  const std::string head = corner.substr(0, corner.find('/'));
  const char* begin = head.c_str();
  char* end = nullptr;
  errno = 0;
  const long v = std::strtol(begin, &end, 10);
  if (head.empty() || end == begin || *end != '\0' || errno == ERANGE || v == 0) {
    Fail(source, line, "bad face corner '" + corner + "'");
  }
  return v;
}

// Planes (unit normal n, offset d: n.x <= d inside) of a hull's faces.
std::vector<std::pair<Eigen::Vector3d, double>> FacePlanes(const TriangleMesh& hull) {
  std::vector<std::pair<Eigen::Vector3d, double>> planes;
  planes.reserve(hull.triangles.size());
  for (const Eigen::Vector3i& t : hull.triangles) {
    const Eigen::Vector3d& a = hull.vertices_m[t[0]];
    const Eigen::Vector3d n = (hull.vertices_m[t[1]] - a).cross(hull.vertices_m[t[2]] - a);
    const double len = n.norm();
    if (len > 0) planes.emplace_back(n / len, n.dot(a) / len);
  }
  return planes;
}

}  // namespace

SimplifiedHull SimplifyHull(const std::vector<Eigen::Vector3d>& points, int max_vertices,
                            double tolerance_m) {
  if (max_vertices < 4) {
    throw std::invalid_argument("SimplifyHull: max_vertices = " + std::to_string(max_vertices) +
                                " must be >= 4");
  }
  if (!(tolerance_m >= 0.0) || !std::isfinite(tolerance_m)) {
    throw std::invalid_argument("SimplifyHull: tolerance_m = " + Num(tolerance_m) +
                                " must be finite and >= 0");
  }
  const TriangleMesh full = ConvexHull(points);
  const std::vector<Eigen::Vector3d>& v = full.vertices_m;
  SimplifiedHull out;
  out.hull_vertices = static_cast<int>(v.size());
  const int count = static_cast<int>(v.size());
  if (count <= 4 || (tolerance_m == 0.0 && count <= max_vertices)) {
    out.points_m = v;
    return out;
  }
  // A large tetrahedron: the lowest x, the vertex farthest from it, the one farthest from their
  // line, the one farthest from their plane (first index on ties).
  auto argmax = [&](auto score) {
    size_t best = 0;
    double best_score = -1.0;
    for (size_t i = 0; i < v.size(); ++i) {
      const double s = score(v[i]);
      if (s > best_score) {
        best_score = s;
        best = i;
      }
    }
    return best;
  };
  std::vector<size_t> kept;
  kept.push_back(argmax([](const Eigen::Vector3d& p) { return -p.x(); }));
  const Eigen::Vector3d a = v[kept[0]];
  kept.push_back(argmax([&](const Eigen::Vector3d& p) { return (p - a).squaredNorm(); }));
  const Eigen::Vector3d ab = (v[kept[1]] - a).normalized();
  kept.push_back(argmax([&](const Eigen::Vector3d& p) { return (p - a).cross(ab).squaredNorm(); }));
  const Eigen::Vector3d n = ab.cross(v[kept[2]] - a).normalized();
  kept.push_back(argmax([&](const Eigen::Vector3d& p) { return std::abs((p - a).dot(n)); }));
  // The greedy choice runs over candidate vertices: at most kSample of the hull's, spread over its
  // vertex list, so that a scan of millions of vertices costs a bounded time per kept vertex.
  // Candidates within the tolerance leave the list. Then every vertex is checked; those still
  // outside by more than the tolerance (the sample missed them, or a face planes' distance
  // grew as the hull changed) become the next candidates.
  constexpr size_t kSample = 4096;
  std::vector<bool> is_kept(v.size(), false);
  for (size_t i : kept) is_kept[i] = true;
  std::vector<size_t> candidates;
  const size_t stride = (v.size() + kSample - 1) / kSample;
  for (size_t i = 0; i < v.size(); i += stride) {
    if (!is_kept[i]) candidates.push_back(i);
  }
  std::vector<Eigen::Vector3d> pts;
  std::vector<std::pair<Eigen::Vector3d, double>> planes;
  auto outside = [&](size_t i) {
    double d = -1e300;
    for (const auto& [normal, offset] : planes) d = std::max(d, normal.dot(v[i]) - offset);
    return d;
  };
  while (true) {
    pts.clear();
    for (size_t i : kept) pts.push_back(v[i]);
    planes = FacePlanes(ConvexHull(pts));
    const bool full = static_cast<int>(kept.size()) >= max_vertices;
    size_t far = 0;
    double far_d = 0.0;
    std::vector<size_t> still;
    for (size_t i : candidates) {
      const double d = outside(i);
      if (d > far_d) {
        far_d = d;
        far = i;
      }
      if (d > tolerance_m) still.push_back(i);
    }
    if (!full && far_d > tolerance_m) {
      kept.push_back(far);
      is_kept[far] = true;
      still.erase(std::find(still.begin(), still.end(), far));
      candidates = std::move(still);
      continue;
    }
    // Every vertex left out, those within the tolerance included.
    out.max_error_m = 0.0;
    candidates.clear();
    for (size_t i = 0; i < v.size(); ++i) {
      if (is_kept[i]) continue;
      const double d = outside(i);
      out.max_error_m = std::max(out.max_error_m, d);
      if (d > tolerance_m) candidates.push_back(i);
    }
    if (full || candidates.empty()) break;
  }
  out.points_m = std::move(pts);
  return out;
}

Mesh ParseObj(const std::string& text, const std::string& source) {
  std::vector<Eigen::Vector3d> vertices;
  Mesh mesh;
  MeshPart current;
  current.name = "default";
  std::set<long> used;
  auto finish = [&]() {
    if (current.face_count > 0) {
      for (long i : used) current.vertices_m.push_back(vertices[static_cast<size_t>(i)]);
      mesh.parts.push_back(std::move(current));
    }
    current = MeshPart();
    used.clear();
  };
  std::istringstream in(text);
  std::string raw;
  int line_no = 0;
  while (std::getline(in, raw)) {
    ++line_no;
    if (!raw.empty() && raw.back() == '\r') raw.pop_back();
    const size_t hash = raw.find('#');
    if (hash != std::string::npos) raw.resize(hash);
    std::istringstream ls(raw);
    std::string key;
    if (!(ls >> key)) continue;
    if (key == "v") {
      std::string t[3];
      if (!(ls >> t[0] >> t[1] >> t[2])) Fail(source, line_no, "a vertex needs 3 coordinates");
      vertices.emplace_back(ParseDouble(t[0], source, line_no), ParseDouble(t[1], source, line_no),
                            ParseDouble(t[2], source, line_no));
      std::string w;
      if (ls >> w) {
        const double wv = ParseDouble(w, source, line_no);
        if (!(wv != 0.0)) Fail(source, line_no, "vertex weight w = 0");
        vertices.back() /= wv;
      }
    } else if (key == "f") {
      std::vector<long> corners;
      std::string c;
      while (ls >> c) {
        long idx = ParseIndex(c, source, line_no);
        const long n = static_cast<long>(vertices.size());
        idx = idx < 0 ? n + idx : idx - 1;
        if (idx < 0 || idx >= n) {
          Fail(source, line_no,
               "face corner '" + c + "' refers to a vertex outside 1.." + std::to_string(n));
        }
        corners.push_back(idx);
      }
      if (corners.size() < 3) {
        Fail(source, line_no,
             "a face needs at least 3 corners, got " + std::to_string(corners.size()));
      }
      used.insert(corners.begin(), corners.end());
      ++current.face_count;
    } else if (key == "o" || key == "g") {
      finish();
      std::string name;
      std::getline(ls, name);
      name.erase(0, name.find_first_not_of(" \t"));
      current.name = name.empty() ? key + std::to_string(mesh.parts.size()) : name;
    }
    // Everything else (vt, vn, mtllib, usemtl, s, l, p, ...) does not shape the object.
  }
  finish();
  if (mesh.parts.empty()) {
    throw std::invalid_argument(source + ": no faces (an object needs at least one face)");
  }
  return mesh;
}

Mesh LoadObj(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw std::invalid_argument(path + ": cannot open the OBJ file");
  std::ostringstream ss;
  ss << f.rdbuf();
  if (f.bad()) throw std::invalid_argument(path + ": cannot read the OBJ file");
  return ParseObj(ss.str(), path);
}

ObjectType MeshToObjectType(const Mesh& mesh, const MeshObjectOptions& options) {
  const std::string name = options.name.empty() ? "mesh" : options.name;
  if (!(options.mass_kg > 0.0) || !std::isfinite(options.mass_kg)) {
    throw std::invalid_argument("mesh '" + name + "': mass_kg = " + Num(options.mass_kg) +
                                " must be finite and > 0");
  }
  if (!(options.scale > 0.0) || !std::isfinite(options.scale)) {
    throw std::invalid_argument("mesh '" + name + "': scale = " + Num(options.scale) +
                                " must be finite and > 0");
  }
  if (options.max_hull_vertices < 8 || options.max_hull_vertices > 1000000) {
    throw std::invalid_argument(
        "mesh '" + name + "': max_hull_vertices = " + std::to_string(options.max_hull_vertices) +
        " must be in [8, 1000000]");
  }
  if (!(options.hull_tolerance_m >= 0.0 && options.hull_tolerance_m <= 0.01)) {
    throw std::invalid_argument("mesh '" + name + "': hull_tolerance_m = " +
                                Num(options.hull_tolerance_m) + " must be in [0, 0.01]");
  }
  if (mesh.parts.empty()) throw std::invalid_argument("mesh '" + name + "' has no parts");
  int simplified = 0, kept_vertices = 0, full_vertices = 0;
  double worst_error = 0.0;
  ObjectType type;
  type.name = name;
  type.description = "mesh with " + std::to_string(mesh.parts.size()) + " convex part(s)";
  type.mass_kg = options.mass_kg;
  type.friction = options.friction;
  for (const MeshPart& mp : mesh.parts) {
    ShapePart part;
    part.kind = PartKind::kConvexHull;
    for (const auto& v : mp.vertices_m) part.points_m.push_back(v * options.scale);
    std::vector<Eigen::Vector3d> distinct = part.points_m;
    std::sort(distinct.begin(), distinct.end(), [](const auto& a, const auto& b) {
      return std::lexicographical_compare(a.data(), a.data() + 3, b.data(), b.data() + 3);
    });
    distinct.erase(std::unique(distinct.begin(), distinct.end()), distinct.end());
    if (distinct.size() < 4) {
      throw std::invalid_argument("mesh '" + name + "': part '" + mp.name + "' has " +
                                  std::to_string(distinct.size()) +
                                  " distinct vertices (a convex hull needs at least 4)");
    }
    double volume = 0.0;
    try {
      volume = part.Volume();
    } catch (const std::invalid_argument&) {
      volume = 0.0;
    }
    if (!(volume > 1e-9)) {
      throw std::invalid_argument("mesh '" + name + "': part '" + mp.name +
                                  "' is flat (its hull's volume is " + Num(volume) +
                                  " m^3; min 1e-9)");
    }
    const SimplifiedHull hull =
        SimplifyHull(part.points_m, options.max_hull_vertices, options.hull_tolerance_m);
    if (hull.points_m.size() < static_cast<size_t>(hull.hull_vertices)) {
      ++simplified;
      kept_vertices += static_cast<int>(hull.points_m.size());
      full_vertices += hull.hull_vertices;
      worst_error = std::max(worst_error, hull.max_error_m);
    }
    part.points_m = hull.points_m;
    type.parts.push_back(std::move(part));
  }
  if (simplified > 0) {
    std::ostringstream note;
    note.setf(std::ios::fixed);
    note.precision(2);
    note << "; " << simplified << " hull(s) simplified from " << full_vertices << " to "
         << kept_vertices << " vertices, at most " << worst_error * 1000.0
         << " mm inside the full hulls";
    type.description += note.str();
  }
  type.Validate();
  return type;
}

ObjectType LoadObjObjectType(const std::string& path, MeshObjectOptions options) {
  if (options.name.empty()) options.name = std::filesystem::path(path).stem().string();
  return MeshToObjectType(LoadObj(path), options);
}

}  // namespace dbp::sim
