#include "dbp/dbp_plus.h"

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cmath>
#include <limits>
#include <numeric>
#include <sstream>
#include <stdexcept>

#include "dbp/check.h"
#include "dbp/footprint.h"
#include "dbp_plus_internal.h"
#include "isa.h"

namespace dbp {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
using Clock = std::chrono::steady_clock;

double MsSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

[[noreturn]] void Bad(const std::string& field, double value, const std::string& range) {
  std::ostringstream os;
  os << "dbp_plus." << field << " must be " << range << ", got " << value;
  throw std::invalid_argument(os.str());
}

// Why a candidate was dropped (the no_grasp message counts them).
enum Blocked {
  kNoObject,
  kTooWide,
  kFinger,
  kPalm,
  kAvoided,
  kOutside,
  kOblique,
  kOffCentre,
  kNumBlocked
};

// The object along one closing line: its run of pixels from the centre out to where the surface
// drops edge_drop below its top, on both sides.
struct Run {
  int blocked = -1;                 // -1: found; else kNoObject, kTooWide or kOutside
  double top_m = kInf;              // smallest obstacle depth along the run
  cv::Point2d lo_m, hi_m;           // lateral positions of the run's two end pixels
  double drop_m = 0.0;              // the drop that ended it
  double outline_m = 0.0;           // the deeper of the two end pixels' depths
};

// A closing line's pixels, read once for the walks with every drop (WalkLine): from the centre
// outwards on each side, consecutive steps that round to the same pixel read once (the pixel
// passes the test again and changes nothing).
struct Line {
  struct Pixel {
    int u, v;
    float d;
    bool known;
  };
  int blocked = -1;   // kOutside or kNoObject: the centre itself rules the line out
  int cu = 0, cv = 0;  // the centre pixel
  double top = kInf;  // the closest known pixel about the centre
  std::vector<Pixel> path[2];
};

// What WalkSteps' callback says of a pixel.
enum class StepVerdict { kOn, kEdge, kOut };

// Walks the half-pixel steps p + i d, i = 1..steps, from the pixel (u, v): each step that rounds
// (RoundHalfAway) to another pixel than the last one is given to `verdict`; on kOn the walk moves
// there, else it stops and returns that verdict, leaving (u, v) at the last pixel on the object;
// kOn when the steps run out. At most 3 max(width, height) + 2 steps are taken, by which a walk
// has left any image (each step moves at least 0.35 px along the major axis), so `verdict` must
// stop a walk that leaves the image. The steps are rounded a chunk at a time (RoundSteps).
template <class Verdict>
StepVerdict WalkSteps(const ObstacleMap& map, cv::Point2d p, cv::Point2d d, int steps, int& u,
                      int& v, const Verdict& verdict) {
  steps = std::min(steps, 3 * std::max(map.depth_m.cols, map.depth_m.rows) + 2);
  constexpr int kChunk = 16;
  const internal::RoundStepsFn round_steps = internal::RoundStepsFor(internal::BestIsa());
  int step_u[kChunk], step_v[kChunk];
  for (int first = 1; first <= steps; first += kChunk) {
    const int count = std::min(kChunk, steps - first + 1);
    round_steps(p, d, first, count, step_u, step_v);
    for (int j = 0; j < count; ++j) {
      if (step_u[j] == u && step_v[j] == v) continue;
      const StepVerdict s = verdict(step_u[j], step_v[j]);
      if (s != StepVerdict::kOn) return s;
      u = step_u[j];
      v = step_v[j];
    }
  }
  return StepVerdict::kOn;
}

// Reads the pixels of the line through `c` along `dir` that a walk with a drop of at most
// `max_drop_m` can reach: on each side up to and including the first pixel that is not known or
// lies more than max_drop_m below the closest of the centre's and that side's pixels before it,
// else up to the image's border or max_px. A walk's top is never above that closest pixel, so
// every walk with a smaller drop stops within what is read.
void ReadLine(const ObstacleMap& map, cv::Point2d c, cv::Point2d dir, double max_px,
              double max_drop_m, Line& line) {
  const cv::Mat& depth = map.depth_m;
  line.blocked = -1;
  line.path[0].clear();
  line.path[1].clear();
  const int cu = internal::RoundHalfAway(c.x), cv_ = internal::RoundHalfAway(c.y);
  line.cu = cu;
  line.cv = cv_;
  if (cu < 0 || cv_ < 0 || cu >= depth.cols || cv_ >= depth.rows || !map.inside.at<uint8_t>(cv_, cu)) {
    line.blocked = kOutside;
    return;
  }
  if (!map.known.at<uint8_t>(cv_, cu)) {
    line.blocked = kNoObject;
    return;
  }
  // The object is made of readings inside the workspace: an obstacle the map put where the image
  // has none (no reading, outside the workspace) is never part of it, and ends its run.
  double top = kInf;
  for (int dv = -1; dv <= 1; ++dv) {
    for (int du = -1; du <= 1; ++du) {
      const int u = cu + du, v = cv_ + dv;
      if (u >= 0 && v >= 0 && u < depth.cols && v < depth.rows && map.known.at<uint8_t>(v, u)) {
        top = std::min(top, static_cast<double>(depth.at<float>(v, u)));
      }
    }
  }
  line.top = top;
  constexpr double kStep = 0.5;
  const int steps = static_cast<int>(std::min(std::ceil(max_px / kStep) + 1.0, 1e9));
  // The images' rows through plain pointers: the stores into the path would otherwise make the
  // compiler reload the matrices' headers at every step.
  const int cols = depth.cols, rows = depth.rows;
  const float* const depth0 = depth.ptr<float>(0);
  const std::size_t depth_stride = depth.step1();
  const uint8_t* const known0 = map.known.ptr<uint8_t>(0);
  const std::size_t known_stride = map.known.step1();
  for (int side = 0; side < 2; ++side) {
    const double s = side == 0 ? -kStep : kStep;
    double side_top = top;
    std::vector<Line::Pixel>& path = line.path[side];
    // The first step is read even when it rounds to the centre: the walk starts from no pixel.
    int u = std::numeric_limits<int>::min(), v = u;
    WalkSteps(map, c, cv::Point2d(s * dir.x, s * dir.y), steps, u, v, [&](int nu, int nv) {
      if (nu < 0 || nv < 0 || nu >= cols || nv >= rows) return StepVerdict::kOut;
      const float d = depth0[nv * depth_stride + nu];
      const bool known = known0[nv * known_stride + nu] != 0;
      path.push_back({nu, nv, d, known});
      if (d > side_top + max_drop_m || !known) return StepVerdict::kEdge;
      side_top = std::min(side_top, static_cast<double>(d));
      return StepVerdict::kOn;
    });
  }
}

// The object along the line read by ReadLine: from the centre, both ways, the run of pixels
// within drop_m (at most ReadLine's max_drop_m) of the run's top; the first pixel deeper than
// that or not known ends it, and no such pixel (the image's border or the stroke) means too wide.
Run WalkLine(const ObstacleMap& map, const Line& line, double drop_m) {
  Run run;
  if (line.blocked >= 0) {
    run.blocked = line.blocked;
    return run;
  }
  const cv::Mat& depth = map.depth_m;
  const int cu = line.cu, cv_ = line.cv;
  double top = line.top;
  if (depth.at<float>(cv_, cu) > top + drop_m) {
    run.blocked = kNoObject;
    return run;
  }
  cv::Point end[2] = {{cu, cv_}, {cu, cv_}};
  for (int side = 0; side < 2; ++side) {
    bool edge = false;
    for (const Line::Pixel& p : line.path[side]) {
      if (p.d > top + drop_m || !p.known) {
        edge = true;
        break;
      }
      top = std::min(top, static_cast<double>(p.d));
      end[side] = {p.u, p.v};
    }
    if (!edge) {
      run.blocked = kTooWide;
      return run;
    }
  }
  // The top may have risen along the way (a slope, a streak of flying pixels): the run ends at
  // the last pixel within drop of the final top, which is no farther than the walk's edge.
  for (int side = 0; side < 2; ++side) {
    end[side] = {cu, cv_};
    for (const Line::Pixel& p : line.path[side]) {
      if (p.d > top + drop_m || !p.known) break;
      end[side] = {p.u, p.v};
    }
  }
  if (depth.at<float>(cv_, cu) > top + drop_m) {
    run.blocked = kNoObject;
    return run;
  }
  run.top_m = top;
  run.drop_m = drop_m;
  const auto lateral = [&](cv::Point p) {
    const double d = depth.at<float>(p.y, p.x);
    return cv::Point2d(map.xn[p.x] * d, map.yn[p.y] * d);
  };
  run.lo_m = lateral(end[0]);
  run.hi_m = lateral(end[1]);
  run.outline_m =
      std::max(depth.at<float>(end[0].y, end[0].x), depth.at<float>(end[1].y, end[1].x));
  return run;
}

// Whether a pixel is in the image, a reading inside the workspace and no deeper than a limit (the
// object's pixels as ObjectAcross and EdgeSlantDeg read them), through plain pointers to the
// map's rows, which the walks would otherwise load from the matrices' headers at every step.
struct ObjectPixels {
  explicit ObjectPixels(const ObstacleMap& map, double limit)
      : depth(map.depth_m.ptr<float>(0)),
        known(map.known.ptr<uint8_t>(0)),
        depth_stride(map.depth_m.step1()),
        known_stride(map.known.step1()),
        cols(map.depth_m.cols),
        rows(map.depth_m.rows),
        limit_m(limit) {}
  bool operator()(int u, int v) const {
    return u >= 0 && v >= 0 && u < cols && v < rows && known[v * known_stride + u] &&
           depth[v * depth_stride + u] <= limit_m;
  }
  const float* depth;
  const uint8_t* known;
  std::size_t depth_stride, known_stride;
  int cols, rows;
  double limit_m;
};

// What the pads face over their width (EdgeSlantDeg's reading): the edges' slant, and the
// farthest edge found on each side along the closing line [m, laterally at the edge pixel's own
// depth], +-infinity where no line found one on that side.
struct EdgeBand {
  double slant_deg = 0.0;
  double lo_m = std::numeric_limits<double>::infinity();
  double hi_m = -std::numeric_limits<double>::infinity();
};
EdgeBand ReadEdgeBand(const ObstacleMap& map, cv::Point2d centre_px, cv::Point2d dir, double top_m,
                      double drop_m, double pad_width_m, double px_per_m, double max_px);

// One clear candidate.
struct Option {
  int region = 0;  // index of its group
  int angle_index = 0;
  int position = 0;  // 0 = centroid, 1 + i = top i
  int offset = 0;    // 0, 1 = -offset, 2 = +offset
  double angle_deg = 0.0;
  cv::Point2d dir;  // the closing direction in the image
  cv::Point2d center_m;
  double opening_m = 0.0;
  double top_m = 0.0;
  double tip_m = 0.0;
  cv::Point2d c_px;     // center_m in the image, at the object's top
  double drop_m = 0.0;  // the drop that ended its run
  double grip_m = 0.0;  // how far below the top the tips must reach
  double pre = 0.0;    // score without the cost term
  double score = 0.0;
  CostTerms terms;
};

// Total order: lower score, then cluster, angle, position, offset.
bool Before(const Option& a, const Option& b, double Option::*key) {
  if (a.*key != b.*key) return a.*key < b.*key;
  if (a.region != b.region) return a.region < b.region;
  if (a.angle_index != b.angle_index) return a.angle_index < b.angle_index;
  if (a.position != b.position) return a.position < b.position;
  return a.offset < b.offset;
}

// A candidate's place, for taking again what blocked it.
struct Blocking {
  cv::Point2d center_m, dir;
  double opening_m = 0.0;
  double top_m = 0.0;
  double grip_m = 0.0;
};

// The deepest the tips may go for the palm (footprint `palm`) over an object whose top lies at
// `top` [m], the tips needing to reach `grip` below it: the palm's underside (tips - finger
// length) stays palm_clearance above every surface under it; the object's own top lies under the
// palm too (a coarse cell may miss it).
double PalmLimit(const ObstacleMap& map, const FootprintOptions& fo, const LateralRect& palm,
                 double top, double grip) {
  const double floor_needed = top + grip;
  const double under =
      MinDepthUnder(map, palm, 0.0, top + fo.finger_length_m,
                    floor_needed - fo.finger_length_m + fo.palm_clearance_m, false);
  return std::min(under, top) + fo.finger_length_m - fo.palm_clearance_m;
}

// The local height maxima of a grid of cells (FindTops, FindSceneTops): cell i holds point[i]
// (x < 0: empty) at depth[i], with rank[i] breaking ties (lower first). A cell is a top when no
// other cell's point within radius_px(i) of its own is closer (or as close with a lower rank);
// returns the tops' cell indices, closest first, at most max_tops.
template <class Radius>
std::vector<std::size_t> CellTops(int cw, int ch, const std::vector<cv::Point>& point,
                                  const std::vector<float>& depth, const std::vector<int>& rank,
                                  Radius radius_px, int max_tops, int cell) {
  const auto before = [&](std::size_t a, std::size_t b) {
    return depth[a] != depth[b] ? depth[a] < depth[b] : rank[a] < rank[b];
  };
  // The closest depth among each cell's eight adjacent cells (+inf for the empty ones). Two
  // points of adjacent cells lie at most 2 cell - 1 px apart along each axis, so within a radius
  // of at least that times sqrt(2) an adjacent cell closer than the cell itself rules it out: the
  // first test of the loop below, done for all cells at once.
  const std::size_t size = static_cast<std::size_t>(cw) * ch;
  thread_local std::vector<float> key, across, adjacent;
  constexpr float kInfF = std::numeric_limits<float>::infinity();
  key.resize(size);
  across.resize(size);
  adjacent.resize(size);
  for (std::size_t i = 0; i < size; ++i) key[i] = point[i].x < 0 ? kInfF : depth[i];
  // Each row's left and right neighbours, and the minimum of the three, through a padded row
  // (+inf at both ends), so that the loops have no branches and vectorise.
  thread_local std::vector<float> padded;
  padded.assign(static_cast<std::size_t>(cw) + 2, kInfF);
  for (int cy = 0; cy < ch; ++cy) {
    const float* k = key.data() + static_cast<std::size_t>(cy) * cw;
    std::copy(k, k + cw, padded.begin() + 1);
    const float* p = padded.data() + 1;
    float* a = across.data() + static_cast<std::size_t>(cy) * cw;
    // The row's own left and right neighbours go to `adjacent` (the rows above and below are
    // added once `across` is complete).
    float* adj = adjacent.data() + static_cast<std::size_t>(cy) * cw;
    for (int cx = 0; cx < cw; ++cx) {
      const float lr = std::min(p[cx - 1], p[cx + 1]);
      adj[cx] = lr;
      a[cx] = std::min(lr, p[cx]);
    }
  }
  for (int cy = 0; cy < ch; ++cy) {
    float* adj = adjacent.data() + static_cast<std::size_t>(cy) * cw;
    if (cy > 0) {
      const float* up = across.data() + static_cast<std::size_t>(cy - 1) * cw;
      for (int cx = 0; cx < cw; ++cx) adj[cx] = std::min(adj[cx], up[cx]);
    }
    if (cy + 1 < ch) {
      const float* down = across.data() + static_cast<std::size_t>(cy + 1) * cw;
      for (int cx = 0; cx < cw; ++cx) adj[cx] = std::min(adj[cx], down[cx]);
    }
  }
  const double adjacent_reach2 = 2.0 * (2 * cell - 1) * (2 * cell - 1);
  std::vector<std::size_t> found;
  for (int cy = 0; cy < ch; ++cy) {
    for (int cx = 0; cx < cw; ++cx) {
      const std::size_t i = static_cast<std::size_t>(cy) * cw + cx;
      if (point[i].x < 0) continue;
      const double radius = radius_px(i);
      if (adjacent[i] < depth[i] && radius * radius >= adjacent_reach2) continue;
      const int r = static_cast<int>(std::ceil(radius / cell));
      // Whether the cells `ring` cells away from this one (along the farther axis) hold a point
      // within the radius that comes first. The rings are tried from the inside out: on noisy
      // depths one of the first two usually rules the cell out, and the answer does not depend
      // on the order.
      const double radius2 = radius * radius;
      const auto beaten = [&](int ring) {
        for (int dy = -ring; dy <= ring; ++dy) {
          const int y = cy + dy;
          if (y < 0 || y >= ch) continue;
          // The whole row on the ring's top and bottom, its two ends on the rows between.
          const int step = dy == -ring || dy == ring ? 1 : 2 * ring;
          for (int dx = -ring; dx <= ring; dx += step) {
            const int x = cx + dx;
            if (x < 0 || x >= cw) continue;
            const std::size_t j = static_cast<std::size_t>(y) * cw + x;
            // The order first (an empty cell's depth orders it anywhere), then whether the cell
            // holds a point, then the distance: near the cell the distance rarely decides.
            if (!before(j, i) || point[j].x < 0) continue;
            const double du = point[j].x - point[i].x, dv = point[j].y - point[i].y;
            if (du * du + dv * dv <= radius2) return true;
          }
        }
        return false;
      };
      bool top = true;
      for (int ring = 1; ring <= r && top; ++ring) top = !beaten(ring);
      if (top) found.push_back(i);
    }
  }
  std::sort(found.begin(), found.end(), before);
  if (static_cast<int>(found.size()) > max_tops) found.resize(max_tops);
  return found;
}

}  // namespace

void DbpPlusOptions::Validate() const {
  if (!(std::isfinite(top_radius_m) && top_radius_m > 0.0 && top_radius_m <= 1.0)) {
    Bad("top_radius_m", top_radius_m, "in (0, 1] m");
  }
  if (max_tops < 0 || max_tops > 64) Bad("max_tops", max_tops, "in [0, 64]");
  if (max_scene_tops < 0 || max_scene_tops > 256) {
    Bad("max_scene_tops", max_scene_tops, "in [0, 256]");
  }
  if (!(std::isfinite(offset_m) && offset_m >= 0.0 && offset_m <= 0.1)) {
    Bad("offset_m", offset_m, "0 (off) or in (0, 0.1] m");
  }
  if (!(std::isfinite(edge_drop_m) && edge_drop_m > 0.0 && edge_drop_m <= 1.0)) {
    Bad("edge_drop_m", edge_drop_m, "in (0, 1] m");
  }
  if (!(std::isfinite(min_grip_m) && min_grip_m > 0.0 && min_grip_m <= 1.0)) {
    Bad("min_grip_m", min_grip_m, "in (0, 1] m");
  }
  if (!(std::isfinite(min_extent_m) && min_extent_m >= 0.0 && min_extent_m <= 1.0)) {
    Bad("min_extent_m", min_extent_m, "in [0, 1] m");
  }
  if (max_clusters < 1) Bad("max_clusters", max_clusters, ">= 1");
  if (max_evaluated < 1) Bad("max_evaluated", max_evaluated, ">= 1");
  if (!(std::isfinite(grip_weight) && grip_weight >= 0.0 && grip_weight <= 10.0)) {
    Bad("grip_weight", grip_weight, "in [0, 10]");
  }
  if (!(std::isfinite(cost_weight_m) && cost_weight_m >= 0.0 && cost_weight_m <= 1.0)) {
    Bad("cost_weight_m", cost_weight_m, "in [0, 1] m");
  }
  if (!(std::isfinite(cost_cap) && cost_cap > 0.0 && cost_cap <= 1e6)) {
    Bad("cost_cap", cost_cap, "in (0, 1e6]");
  }
  if (!(std::isfinite(max_edge_slant_deg) && max_edge_slant_deg >= 0.0 &&
        max_edge_slant_deg <= 90.0)) {
    Bad("max_edge_slant_deg", max_edge_slant_deg, "in [0, 90] degrees (90: off)");
  }
  if (!(std::isfinite(max_off_centre) && max_off_centre >= 0.0 && max_off_centre <= 1.0)) {
    Bad("max_off_centre", max_off_centre, "in [0, 1] (1: off)");
  }
}

std::vector<cv::Point> FindTops(const PixelSet& pixels, const Region& region, double radius_px,
                                int max_tops) {
  if (!(std::isfinite(radius_px) && radius_px > 0.0)) {
    std::ostringstream os;
    os << "FindTops: radius_px must be finite and > 0, got " << radius_px;
    throw std::invalid_argument(os.str());
  }
  if (max_tops < 0) {
    throw std::invalid_argument("FindTops: max_tops must be >= 0, got " +
                                std::to_string(max_tops));
  }
  std::vector<cv::Point> tops;
  if (max_tops == 0 || region.members.empty()) return tops;
  constexpr int kCell = 4;
  int u0 = std::numeric_limits<int>::max(), v0 = u0, u1 = -1, v1 = -1;
  for (const int i : region.members) {
    if (i < 0 || static_cast<std::size_t>(i) >= pixels.pixels.size() ||
        pixels.depth_m.size() != pixels.pixels.size()) {
      throw std::invalid_argument("FindTops: member " + std::to_string(i) +
                                  " is not a pixel of the pixel set");
    }
    const cv::Point& p = pixels.pixels[i];
    u0 = std::min(u0, p.x);
    v0 = std::min(v0, p.y);
    u1 = std::max(u1, p.x);
    v1 = std::max(v1, p.y);
  }
  const int cw = (u1 - u0) / kCell + 1, ch = (v1 - v0) / kCell + 1;
  // Per cell: the closest member (depth, then raster order, which is the members' order). The
  // cell's closest depth so far is kept beside it, and the choice made without a branch.
  std::vector<int> best(static_cast<std::size_t>(cw) * ch, -1);
  thread_local std::vector<float> best_depth;
  best_depth.assign(best.size(), 0.0f);
  for (const int i : region.members) {
    const cv::Point& p = pixels.pixels[i];
    const std::size_t c = static_cast<std::size_t>(static_cast<unsigned>(p.y - v0) / kCell) * cw +
                          static_cast<unsigned>(p.x - u0) / kCell;
    const float d = pixels.depth_m[i];
    const bool take = (best[c] < 0) | (d < best_depth[c]);
    best[c] = take ? i : best[c];
    best_depth[c] = take ? d : best_depth[c];
  }
  std::vector<cv::Point> point(best.size(), cv::Point(-1, -1));
  std::vector<float> depth(best.size(), 0.0f);
  for (std::size_t c = 0; c < best.size(); ++c) {
    if (best[c] < 0) continue;
    point[c] = pixels.pixels[best[c]];
    depth[c] = pixels.depth_m[best[c]];
  }
  for (const std::size_t c : CellTops(cw, ch, point, depth, best, [&](std::size_t) { return radius_px; },
                                      max_tops, kCell)) {
    tops.push_back(point[c]);
  }
  return tops;
}

std::vector<cv::Point> FindSceneTops(const ObstacleMap& map, double top_radius_m, int max_tops) {
  if (!(std::isfinite(top_radius_m) && top_radius_m > 0.0)) {
    std::ostringstream os;
    os << "FindSceneTops: top_radius_m must be finite and > 0, got " << top_radius_m;
    throw std::invalid_argument(os.str());
  }
  if (max_tops < 0) {
    throw std::invalid_argument("FindSceneTops: max_tops must be >= 0, got " +
                                std::to_string(max_tops));
  }
  std::vector<cv::Point> tops;
  if (max_tops == 0 || map.depth_m.empty()) return tops;
  constexpr int kCell = ObstacleMap::kCell;
  const int width = map.depth_m.cols, height = map.depth_m.rows;
  const int cw = (width + kCell - 1) / kCell, ch = (height + kCell - 1) / kCell;
  std::vector<cv::Point> best(static_cast<std::size_t>(cw) * ch, cv::Point(-1, -1));
  std::vector<float> depth(best.size(), std::numeric_limits<float>::infinity());
  if (map.coarse_known_m.rows == ch && map.coarse_known_m.cols == cw &&
      map.coarse_known_px.size() == map.coarse_known_m.size()) {
    // MakeObstacleMap's cells of the known pixels.
    for (int cy = 0; cy < ch; ++cy) {
      const float* d = map.coarse_known_m.ptr<float>(cy);
      const cv::Vec2i* px = map.coarse_known_px.ptr<cv::Vec2i>(cy);
      for (int cx = 0; cx < cw; ++cx) {
        const std::size_t c = static_cast<std::size_t>(cy) * cw + cx;
        depth[c] = d[cx];
        best[c] = {px[cx][0], px[cx][1]};
      }
    }
  } else {
    for (int v = 0; v < height; ++v) {
      const float* d = map.depth_m.ptr<float>(v);
      const uint8_t* known = map.known.ptr<uint8_t>(v);
      for (int u = 0; u < width; ++u) {
        if (!known[u]) continue;
        const std::size_t c = static_cast<std::size_t>(v / kCell) * cw + u / kCell;
        if (d[u] < depth[c]) {
          depth[c] = d[u];
          best[c] = {u, v};
        }
      }
    }
  }
  const double fx = map.intrinsics.fx;
  std::vector<int> rank(best.size());
  std::iota(rank.begin(), rank.end(), 0);
  for (const std::size_t c :
       CellTops(cw, ch, best, depth, rank,
                [&](std::size_t i) { return fx * top_radius_m / depth[i]; }, max_tops, kCell)) {
    tops.push_back(best[c]);
  }
  return tops;
}

AcrossExtent ObjectAcross(const ObstacleMap& map, cv::Point2d centre_px, cv::Point2d dir,
                          double top_m, double drop_m, double max_px) {
  if (!(std::isfinite(centre_px.x) && std::isfinite(centre_px.y) && std::isfinite(dir.x) &&
        std::isfinite(dir.y) && std::abs(std::hypot(dir.x, dir.y) - 1.0) < 1e-6 &&
        std::isfinite(top_m) && std::isfinite(drop_m) && drop_m > 0.0 && std::isfinite(max_px) &&
        max_px > 0.0)) {
    std::ostringstream os;
    os << "ObjectAcross: needs a finite centre, a unit direction and finite top, drop > 0 and "
          "max_px > 0; got centre ("
       << centre_px.x << ", " << centre_px.y << "), direction (" << dir.x << ", " << dir.y
       << "), top " << top_m << ", drop " << drop_m << ", max_px " << max_px;
    throw std::invalid_argument(os.str());
  }
  const cv::Mat& depth = map.depth_m;
  const cv::Point2d across(-dir.y, dir.x);
  const ObjectPixels on_object(map, top_m + drop_m);
  AcrossExtent extent;
  const int cu = internal::RoundHalfAway(centre_px.x), cv_ = internal::RoundHalfAway(centre_px.y);
  if (!on_object(cu, cv_)) return extent;
  extent.on_object = true;
  const Intrinsics& k = map.intrinsics;
  const double centre = (centre_px.x - k.cx) / k.fx * top_m * across.x +
                        (centre_px.y - k.cy) / k.fy * top_m * across.y;
  constexpr double kStep = 0.5;
  const int steps = static_cast<int>(std::min(std::ceil(max_px / kStep), 1e9));
  for (int side = 0; side < 2; ++side) {
    const double sign = side == 0 ? -1.0 : 1.0;
    int u = cu, v = cv_;
    const StepVerdict end =
        WalkSteps(map, centre_px, cv::Point2d(kStep * sign * across.x, kStep * sign * across.y),
                  steps, u, v, [&](int nu, int nv) {
                    if (nu < 0 || nv < 0 || nu >= depth.cols || nv >= depth.rows)
                      return StepVerdict::kOut;
                    return on_object(nu, nv) ? StepVerdict::kOn : StepVerdict::kEdge;
                  });
    const bool open = end != StepVerdict::kEdge;
    const double d = depth.ptr<float>(v)[u];
    const double at = map.xn[u] * d * across.x + map.yn[v] * d * across.y - centre;
    if (side == 0) {
      extent.lo_m = std::min(at, 0.0);
      extent.lo_open = open;
    } else {
      extent.hi_m = std::max(at, 0.0);
      extent.hi_open = open;
    }
  }
  return extent;
}

double EdgeSlantDeg(const ObstacleMap& map, cv::Point2d centre_px, cv::Point2d dir, double top_m,
                    double drop_m, double pad_width_m, double px_per_m, double max_px) {
  return ReadEdgeBand(map, centre_px, dir, top_m, drop_m, pad_width_m, px_per_m, max_px).slant_deg;
}

namespace {

EdgeBand ReadEdgeBand(const ObstacleMap& map, cv::Point2d centre_px, cv::Point2d dir, double top_m,
                      double drop_m, double pad_width_m, double px_per_m, double max_px) {
  if (!(std::isfinite(centre_px.x) && std::isfinite(centre_px.y) && std::isfinite(dir.x) &&
        std::isfinite(dir.y) && std::abs(std::hypot(dir.x, dir.y) - 1.0) < 1e-6 &&
        std::isfinite(top_m) && std::isfinite(drop_m) && drop_m > 0.0 &&
        std::isfinite(pad_width_m) && pad_width_m > 0.0 && std::isfinite(px_per_m) &&
        px_per_m > 0.0 && std::isfinite(max_px) && max_px > 0.0)) {
    std::ostringstream os;
    os << "EdgeSlantDeg: needs a finite centre, a unit direction and finite top, drop > 0, pad "
          "width > 0, px_per_m > 0 and max_px > 0; got centre ("
       << centre_px.x << ", " << centre_px.y << "), direction (" << dir.x << ", " << dir.y
       << "), top " << top_m << ", drop " << drop_m << ", pad width " << pad_width_m
       << ", px_per_m " << px_per_m << ", max_px " << max_px;
    throw std::invalid_argument(os.str());
  }
  const cv::Mat& depth = map.depth_m;
  const cv::Point2d across(-dir.y, dir.x);
  const ObjectPixels on_object(map, top_m + drop_m);
  // A point's position along the closing line, laterally at its own depth [m].
  const auto along = [&](int u, int v) {
    const double d = depth.ptr<float>(v)[u];
    return map.xn[u] * d * dir.x + map.yn[v] * d * dir.y;
  };
  constexpr double kFractions[5] = {0.0, -0.4, -0.2, 0.2, 0.4};
  constexpr double kStep = 0.5;
  const int steps = static_cast<int>(std::min(std::ceil(max_px / kStep), 1e9));
  EdgeBand band;
  double& worst = band.slant_deg;
  for (int side = 0; side < 2; ++side) {
    const double sign = side == 0 ? -1.0 : 1.0;
    // Least squares of the edge's position e against the offset a.
    double n = 0, sa = 0, se = 0, saa = 0, sae = 0;
    for (const double fraction : kFractions) {
      const double a = fraction * pad_width_m;
      const cv::Point2d p = centre_px + a * px_per_m * across;
      int u = internal::RoundHalfAway(p.x), v = internal::RoundHalfAway(p.y);
      if (!on_object(u, v)) continue;  // the pad reaches past the object's end here
      const StepVerdict end =
          WalkSteps(map, p, cv::Point2d(kStep * sign * dir.x, kStep * sign * dir.y), steps, u, v,
                    [&](int nu, int nv) {
                      return on_object(nu, nv) ? StepVerdict::kOn : StepVerdict::kEdge;
                    });
      if (end != StepVerdict::kEdge) continue;  // no edge within the stroke
      const double e = along(u, v);
      if (side == 0) {
        band.lo_m = std::min(band.lo_m, e);
      } else {
        band.hi_m = std::max(band.hi_m, e);
      }
      n += 1;
      sa += a;
      se += e;
      saa += a * a;
      sae += a * e;
    }
    if (n < 3) continue;
    const double var = saa - sa * sa / n;
    if (var <= 0.0) continue;
    const double slope = (sae - sa * se / n) / var;
    worst = std::max(worst, std::atan(std::abs(slope)) * 180.0 / M_PI);
  }
  return band;
}

}  // namespace

namespace internal {
namespace {

// RoundSteps (dbp_plus_internal.h), written once and compiled for each instruction set (isa.h);
// the file is compiled without contraction, so each product and sum rounds alike in all of them.
DBP_ALWAYS_INLINE void RoundStepsBody(cv::Point2d c, cv::Point2d d, int first, int count, int* u,
                                      int* v) {
  for (int j = 0; j < count; ++j) {
    const double x = c.x + (first + j) * d.x, y = c.y + (first + j) * d.y;
    const int tx = static_cast<int>(x), ty = static_cast<int>(y);
    const double fx = x - tx, fy = y - ty;
    u[j] = tx + (fx >= 0.5 ? 1 : 0) - (fx <= -0.5 ? 1 : 0);
    v[j] = ty + (fy >= 0.5 ? 1 : 0) - (fy <= -0.5 ? 1 : 0);
  }
}

void RoundStepsBaseline(cv::Point2d c, cv::Point2d d, int first, int count, int* u, int* v) {
  RoundStepsBody(c, d, first, count, u, v);
}

#if DBP_HAVE_X86_KERNELS
__attribute__((target("avx2"))) void RoundStepsAvx2(cv::Point2d c, cv::Point2d d, int first,
                                                    int count, int* u, int* v) {
  RoundStepsBody(c, d, first, count, u, v);
}

__attribute__((target("avx512f"))) void RoundStepsAvx512(cv::Point2d c, cv::Point2d d, int first,
                                                         int count, int* u, int* v) {
  RoundStepsBody(c, d, first, count, u, v);
}
#endif

}  // namespace

RoundStepsFn RoundStepsFor(Isa isa) {
  switch (isa) {
#if DBP_HAVE_X86_KERNELS
    case Isa::kAvx512:
      return RoundStepsAvx512;
    case Isa::kAvx2:
      return RoundStepsAvx2;
#endif
    default:
      return RoundStepsBaseline;
  }
}

void PlanDbpPlus(const cv::Mat& depth_m, const PlanInput& input, const PlannerOptions& options,
                 const std::vector<char>& reachable, PlanResult& result) {
  PlanDiagnostics& diag = result.diagnostics;
  const Intrinsics& k = input.intrinsics;
  const FootprintOptions& fo = options.footprint;
  const DbpPlusOptions& po = options.plus;
  const double fx = k.fx;

  auto t = Clock::now();
  const ObstacleMap map = MakeObstacleMap(depth_m, k, input.workspace, fo, input.background_m);
  result.timing_ms["map"] = MsSince(t);
  t = Clock::now();
  diag.ddi_m = ComputeDdi(depth_m, options.ddi);
  result.timing_ms["ddi"] = MsSince(t);

  t = Clock::now();
  // Groups of candidate centres: each reachable cluster (centroid and tops), then each scene top
  // outside every cluster; examined closest first.
  struct Group {
    int region = -1;      // index into the regions, -1 for a scene top
    int cluster_id = 0;   // the cluster's id; a scene top: number of clusters + its rank
    double depth_m = 0.0;
    double px_per_m = 0.0;
    std::vector<cv::Point2d> positions;
  };
  std::vector<Group> groups;
  const auto t_tops = Clock::now();
  for (std::size_t i = 0; i < diag.regions.size(); ++i) {
    if (!reachable[i]) continue;
    const Region& region = diag.regions[i];
    Group g;
    g.region = static_cast<int>(i);
    g.cluster_id = region.id;
    g.depth_m = region.min_depth_m;
    g.px_per_m = fx / region.median_depth_m;
    g.positions.push_back(region.centroid_px);
    for (const cv::Point& p : FindTops(diag.kept, region, po.top_radius_m * g.px_per_m, po.max_tops)) {
      g.positions.emplace_back(p.x, p.y);
    }
    groups.push_back(std::move(g));
  }
  const std::vector<cv::Point> scene_tops = FindSceneTops(map, po.top_radius_m, po.max_scene_tops);
  for (std::size_t i = 0; i < scene_tops.size(); ++i) {
    const cv::Point& p = scene_tops[i];
    if (!diag.labels.empty() && diag.labels.at<int>(p.y, p.x) >= 0) continue;  // a cluster's
    Group g;
    g.cluster_id = static_cast<int>(diag.regions.size() + i);
    g.depth_m = map.depth_m.at<float>(p.y, p.x);
    g.px_per_m = fx / g.depth_m;
    g.positions.emplace_back(p.x, p.y);
    groups.push_back(std::move(g));
  }
  result.timing_ms["tops"] = MsSince(t_tops);
  double walk_ms = 0.0, check_ms = 0.0, cost_ms = 0.0;
  std::vector<int> order(groups.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int a, int b) {
    return groups[a].depth_m != groups[b].depth_m ? groups[a].depth_m < groups[b].depth_m : a < b;
  });
  const int n = options.candidates.num_angles;
  const double max_open = std::min(fo.stroke_m, options.modifier.max_opening_m);
  const double fixed = options.modifier.fixed_width_m;
  const double margin = options.modifier.margin_m;
  const double need_extra = fixed > 0.0 ? 0.0 : margin;
  const double max_grip = options.reach.max_grip_depth_m;
  // The tips: as deep as `limit` (the palm's and the fingers' limits) and the reach cap allow.
  const auto deepest_tip = [&](double top, double limit, double grip) {
    return max_grip > 0.0 ? std::min(limit, top + std::max(max_grip, grip)) : limit;
  };
  // The score without the cost term: higher objects and deeper tips first. Monotonic in the
  // tips' depth, so the deepest tips allowed give a bound.
  const auto pre_score = [&](double top, double tip) { return top - po.grip_weight * (tip - top); };
  int blocked[kNumBlocked] = {};
  int num_candidates = 0, clusters_with_grasp = 0, clusters_examined = 0;
  std::vector<Option> chosen;
  const bool check_edges = po.max_edge_slant_deg < 90.0;
  const bool check_centre = po.max_off_centre < 1.0;
  const bool widen = fixed <= 0.0 && po.widen_to_edges;
  // The candidates the fingers blocked, for the counts of a frame where none clears.
  thread_local std::vector<Blocking> finger_blocked;
  // The candidates of every group, in up to three passes: the first (strict) takes only
  // candidates whose object edges face the pads (EdgeSlantDeg within max_edge_slant_deg), whose
  // closing line lies near the object's middle across it (ObjectAcross, max_off_centre) and whose
  // tips reach the object's outline (grip_to_outline); when it finds none and best_effort is on,
  // the second drops the edge and middle checks, and the third, when that finds none either, the
  // outline too. Their grasps are best-effort ones.
  const std::size_t candidates_before = diag.candidates.size();
  const double half_pad = 0.5 * fo.finger_width_m;
  // How far across a closing line the object is read: longer than any object a bin holds.
  constexpr double kMaxAcrossM = 0.3;
  // How far the closing line lies off the object's middle across it [m], signed (towards hi),
  // or 0 when within max_off_centre of the half extent or half a pad of it.
  const auto off_middle_m = [&](const AcrossExtent& ax) {
    const double mid = 0.5 * (ax.lo_m + ax.hi_m), half = 0.5 * (ax.hi_m - ax.lo_m);
    return std::abs(mid) > std::max(po.max_off_centre * half, half_pad) ? mid : 0.0;
  };
  // Walked candidates whose tips must reach deeper than min_grip_m (every pass counts; the first
  // pass's count is taken below).
  int deeper = 0;
  const auto select = [&](bool strict, bool outline) {
    finger_blocked.clear();
    for (const int gi : order) {
      if (clusters_with_grasp >= po.max_clusters) break;
      ++clusters_examined;
      const Group& group = groups[gi];
      const double px_per_m = group.px_per_m;
      const std::vector<cv::Point2d>& positions = group.positions;
      const double offset_px = po.offset_m * px_per_m;
      const int num_offsets = po.offset_m > 0.0 ? 3 : 1;
      // First the object along every closing line (cheap), then the footprint checks (costly),
      // best bound first: a candidate's score without the cost term is at least its bound (the
      // score with the deepest tips the palm and the reach cap allow), so once max_evaluated clear
      // candidates are better than a candidate's bound it cannot be among them, nor can any
      // later one. The kept candidates are the same as when every one is checked; only the counts
      // of what blocked the others are not taken, and they are reported only when no candidate of
      // any group is clear.
      auto t_stage = Clock::now();
      thread_local std::vector<Option> walked;
      walked.clear();
      thread_local Line line;
      for (int pi = 0; pi < static_cast<int>(positions.size()); ++pi) {
        for (int a = 0; a < n; ++a) {
          const double angle = a * 180.0 / n;
          const double rad = angle * M_PI / 180.0;
          const cv::Point2d dir(a == 0 ? 1.0 : std::cos(rad), std::sin(rad));
          const cv::Point2d across(-dir.y, dir.x);
          // Offset 3: the centre moved across the closing line to the object's middle, when the
          // first candidate's line lies off it (the check below would refuse it).
          double centred_px = 0.0;
          bool centred = false;
          for (int oi = 0; oi < 4; ++oi) {
            if (oi == 3 ? !centred : oi >= num_offsets) continue;
            ++num_candidates;
            const double shift = oi == 0   ? 0.0
                                 : oi == 1 ? -offset_px
                                 : oi == 2 ? offset_px
                                           : centred_px;
            const cv::Point2d c = positions[pi] + shift * across;
            // The object's edges where the surface lies twice edge_drop below its top (the fingers
            // then straddle its bulge down to there); a low object on a floor has no such edge
            // within the stroke, and gets the edges at edge_drop.
            ReadLine(map, c, dir, max_open * px_per_m + 2.0, 2.0 * po.edge_drop_m, line);
            Run run = WalkLine(map, line, 2.0 * po.edge_drop_m);
            if (run.blocked == kTooWide ||
                (run.blocked < 0 &&
                 std::abs((run.hi_m - run.lo_m).dot(dir)) + run.top_m / fx + need_extra >
                     max_open)) {
              run = WalkLine(map, line, po.edge_drop_m);
            }
            if (run.blocked >= 0) {
              ++blocked[run.blocked];
              continue;
            }
            const double top = run.top_m;
            const double extent = std::abs((run.hi_m - run.lo_m).dot(dir)) + top / fx;
            if (extent < po.min_extent_m) {
              ++blocked[kNoObject];
              continue;
            }
            if (extent + need_extra > max_open) {
              ++blocked[kTooWide];
              continue;
            }
            Option o;
            o.region = gi;
            o.angle_index = a;
            o.position = pi;
            o.offset = oi;
            o.angle_deg = angle;
            o.dir = dir;
            o.center_m = 0.5 * (run.lo_m + run.hi_m);
            o.opening_m = fixed > 0.0 ? std::min(fixed, max_open) : extent + margin;
            o.top_m = top;
            // The edges are read from the run's middle, where the pads close about.
            o.c_px = cv::Point2d(k.cx + fx * o.center_m.x / top, k.cy + k.fy * o.center_m.y / top);
            o.drop_m = run.drop_m;
            // The pads reach the object's outline along the line (where the run ended): above
            // it, on a rounded object (a lying can, a ball), they would meet a surface that
            // faces upwards.
            o.grip_m = outline ? std::max(po.min_grip_m, run.outline_m - top) : po.min_grip_m;
            deeper += o.grip_m > po.min_grip_m;
            if (oi == 0 && strict && check_centre) {
              const double mid = off_middle_m(
                  ObjectAcross(map, o.c_px, dir, top, o.drop_m, kMaxAcrossM * px_per_m));
              if (mid != 0.0) {
                centred = true;
                centred_px = mid * fx / top;
              }
            }
            o.pre = pre_score(
                top, deepest_tip(top, top + fo.finger_length_m - fo.palm_clearance_m, o.grip_m));
            walked.push_back(o);
          }
        }
      }
      // Sorted by index (an option is large): Before is a total order, so the order is the same.
      thread_local std::vector<int> by_bound;
      by_bound.resize(walked.size());
      std::iota(by_bound.begin(), by_bound.end(), 0);
      std::sort(by_bound.begin(), by_bound.end(),
                [&](int a, int b) { return Before(walked[a], walked[b], &Option::pre); });
      walk_ms += MsSince(t_stage);
      t_stage = Clock::now();
      // The best max_evaluated clear candidates so far, best first.
      std::vector<Option> clear;
      const auto beaten = [&](const Option& o) {
        return static_cast<int>(clear.size()) >= po.max_evaluated &&
               Before(clear.back(), o, &Option::pre);
      };
      for (const int wi : by_bound) {
        Option& o = walked[wi];
        if (beaten(o)) break;  // sorted by bound: so is every later one
        const double top = o.top_m;
        const GripperRects rects = MakeGripperRects(fo, o.center_m, o.dir, o.opening_m);
        const double floor_needed = top + o.grip_m;  // shallowest acceptable tips
        // The fingers first: they block most candidates, and their small rectangles stop at the
        // first surface above their limit, where the palm's large one, which rarely blocks, is
        // read to its end. They are read down to the deepest depth the palm's limit can allow
        // (below), and what lies deeper than the limit it does allow is dropped afterwards: the
        // same minimum as when read after the palm. A candidate either check blocks is not clear
        // whichever comes first; only the counts of what blocked it differ, and they are taken
        // again in the palm-first order when they are reported (no candidate clears).
        const double stop = floor_needed + fo.finger_clearance_m;
        const double far_any = top + fo.finger_length_m + fo.finger_clearance_m;
        double finger = MinDepthUnder(map, rects.finger[0], 0.0, far_any, stop, false);
        if (finger >= stop) {
          finger = std::min(finger, MinDepthUnder(map, rects.finger[1], 0.0, far_any, stop, false));
        }
        if (finger - fo.finger_clearance_m < floor_needed) {
          ++blocked[kFinger];
          finger_blocked.push_back({o.center_m, o.dir, o.opening_m, top, o.grip_m});
          continue;
        }
        // Palm: its underside (tips - finger length) stays palm_clearance above everything. At
        // full resolution: on the coarse cells a cell's closest pixel may lie just outside the
        // palm while another pixel of the cell, as close, lies inside (the property test finds
        // such palms on tall neighbours' edges).
        const double palm_limit = PalmLimit(map, fo, rects.palm, top, o.grip_m);
        if (palm_limit < floor_needed) {
          ++blocked[kPalm];
          continue;
        }
        // The bound again with the palm's limit: the candidate need not go on when even the
        // deepest tips the palm allows cannot make it one of the best.
        o.pre = pre_score(top, deepest_tip(top, palm_limit, o.grip_m));
        if (beaten(o)) continue;
        // The edges last of the checks that can refuse it: a candidate the fingers or the palm
        // block is not read, so an oblique one is a clear one (and the best-effort pass, which
        // takes them, finds something).
        const bool read_edges = (strict && check_edges) || widen;
        const EdgeBand band =
            read_edges ? ReadEdgeBand(map, o.c_px, o.dir, top, o.drop_m, fo.finger_width_m,
                                      px_per_m, max_open * px_per_m + 2.0)
                       : EdgeBand();
        if (strict && check_edges && band.slant_deg > po.max_edge_slant_deg) {
          ++blocked[kOblique];
          continue;
        }
        // The pads open wider than the object over their whole width, not only on the closing
        // line: an edge that slants within the limit, or a corner, reaches past the run's ends
        // beside it (widen_to_edges). Only where the fingers clear at the wider opening too; else
        // the opening stays as it was (and the fingers as they were read).
        if (widen && std::isfinite(band.lo_m) && std::isfinite(band.hi_m)) {
          const double c = o.center_m.dot(o.dir);
          const double need = 2.0 * std::max(band.hi_m - c, c - band.lo_m) + top / fx + margin;
          if (need > o.opening_m) {
            const double wide = std::min(need, max_open);
            const GripperRects wider = MakeGripperRects(fo, o.center_m, o.dir, wide);
            const double at_wide =
                std::min(MinDepthUnder(map, wider.finger[0], 0.0, far_any, stop, false),
                         MinDepthUnder(map, wider.finger[1], 0.0, far_any, stop, false));
            if (at_wide - fo.finger_clearance_m >= floor_needed) {
              o.opening_m = wide;
              finger = at_wide;
            }
          }
        }
        if (strict && check_centre &&
            off_middle_m(ObjectAcross(map, o.c_px, o.dir, top, o.drop_m, kMaxAcrossM * px_per_m)) !=
                0.0) {
          ++blocked[kOffCentre];
          continue;
        }
        // The fingers' minimum over the depths down to the palm's limit (plus the clearance), as
        // MinDepthUnder reads that range: nothing there, and it is +inf. (It only rises, so the
        // fingers still clear.)
        const double far = std::min(palm_limit, top + fo.finger_length_m) + fo.finger_clearance_m;
        if (!(finger <= static_cast<float>(std::min(far, map.max_depth_m)))) finger = kInf;
        const double finger_limit = finger - fo.finger_clearance_m;
        o.tip_m = deepest_tip(top, std::min(palm_limit, finger_limit), o.grip_m);
        if (!input.avoid.empty() &&
            InAvoidPlace(input.avoid, Eigen::Vector3d(o.center_m.x, o.center_m.y, o.tip_m))) {
          ++blocked[kAvoided];
          continue;
        }
        o.pre = pre_score(top, o.tip_m);
        if (beaten(o)) continue;
        clear.insert(std::upper_bound(clear.begin(), clear.end(), o,
                                      [](const Option& a, const Option& b) {
                                        return Before(a, b, &Option::pre);
                                      }),
                     o);
        if (static_cast<int>(clear.size()) > po.max_evaluated) clear.pop_back();
      }
      check_ms += MsSince(t_stage);
      t_stage = Clock::now();
      if (clear.empty()) continue;
      ++clusters_with_grasp;
      for (Option& o : clear) {
        // DBP's cost e on the profile through the centre, x_l at the object's depth.
        const cv::Point2d c_px(k.cx + fx * o.center_m.x / o.top_m,
                               k.cy + k.fy * o.center_m.y / o.top_m);
        const double x_l = fx * options.evaluator.max_opening_m / o.top_m;
        const Profile profile =
            SampleProfile(diag.ddi_m, c_px, o.angle_deg, x_l, options.evaluator.sample_step_px);
        o.terms = EvaluateProfile(profile, x_l, options.evaluator);
        o.score = o.pre + po.cost_weight_m * std::min(o.terms.e, po.cost_cap);
        ScoredCandidate s;
        s.candidate.region_index = group.region;
        s.candidate.cluster_id = group.cluster_id;
        s.candidate.angle_index = o.angle_index;
        s.candidate.center_px = c_px;
        s.candidate.angle_deg = o.angle_deg;
        s.candidate.width_px = o.opening_m * fx / o.top_m;
        s.x_l_px = x_l;
        s.terms = o.terms;
        diag.candidates.push_back(s);
      }
      std::sort(clear.begin(), clear.end(),
                [](const Option& a, const Option& b) { return Before(a, b, &Option::score); });
      const int keep = std::min<int>(options.grasps_per_cluster, static_cast<int>(clear.size()));
      chosen.insert(chosen.end(), clear.begin(), clear.begin() + keep);
      cost_ms += MsSince(t_stage);
    }
  };
  select(check_edges || check_centre, po.grip_to_outline);
  // The candidates the first pass found oblique or off the object's middle, and those whose
  // tips had to reach deeper than min_grip_m.
  const int oblique = blocked[kOblique], off_centre = blocked[kOffCentre];
  const int shallow = deeper;
  // Best effort: the second pass without the edge and middle checks, the third without the
  // outline too.
  bool best_effort = false;
  bool last_outline = po.grip_to_outline;
  const auto again = [&](bool outline) {
    last_outline = outline;
    std::fill(std::begin(blocked), std::end(blocked), 0);
    num_candidates = clusters_with_grasp = clusters_examined = 0;
    diag.candidates.resize(candidates_before);
    best_effort = true;
    select(false, outline);
  };
  if (chosen.empty() && po.best_effort && oblique + off_centre > 0) again(po.grip_to_outline);
  if (chosen.empty() && po.best_effort && shallow > 0) again(false);
  std::sort(chosen.begin(), chosen.end(),
            [](const Option& a, const Option& b) { return Before(a, b, &Option::score); });
  result.timing_ms["footprint"] = MsSince(t);
  result.timing_ms["walk"] = walk_ms;
  result.timing_ms["check"] = check_ms;
  result.timing_ms["cost"] = cost_ms;

  if (chosen.empty()) {
    // Every candidate was checked (none clears, so none was skipped): those the fingers blocked
    // count as blocked by the palm when the palm blocks them too, as when it is checked first.
    for (const Blocking& b : finger_blocked) {
      const GripperRects rects = MakeGripperRects(fo, b.center_m, b.dir, b.opening_m);
      if (PalmLimit(map, fo, rects.palm, b.top_m, b.grip_m) < b.top_m + b.grip_m) {
        --blocked[kFinger];
        ++blocked[kPalm];
      }
    }
    std::ostringstream os;
    os << "no DBP+ candidate of the " << clusters_examined
       << " clusters and scene tops examined clears: of " << num_candidates << " candidates, "
       << blocked[kFinger]
       << " were blocked under a finger (a surface less than footprint.finger_clearance_m = "
       << fo.finger_clearance_m << " m below the tips at dbp_plus.min_grip_m = " << po.min_grip_m
       << " m of grip"
       << (last_outline ? " or down to the object's outline, dbp_plus.grip_to_outline" : "")
       << "), " << blocked[kPalm] << " under the palm, " << blocked[kOutside]
       << " had their centre outside the workspace, " << blocked[kTooWide]
       << " were wider than the opening or had no edge in the image, " << blocked[kNoObject]
       << " had no object (or one narrower than dbp_plus.min_extent_m) under the centre, "
       << blocked[kAvoided] << " lay in one of the " << input.avoid.size() << " places to avoid";
    if (blocked[kOblique] > 0) {
      os << ", " << blocked[kOblique]
         << " faced an object edge slanting from a pad by more than dbp_plus.max_edge_slant_deg = "
         << po.max_edge_slant_deg << " degrees";
    }
    if (blocked[kOffCentre] > 0) {
      os << ", " << blocked[kOffCentre]
         << " closed off the object's middle across the closing line by more than "
            "dbp_plus.max_off_centre = "
         << po.max_off_centre << " of its half extent";
    }
    if (!po.best_effort && blocked[kOblique] + blocked[kOffCentre] + shallow > 0) {
      os << " (dbp_plus.best_effort is off)";
    }
    result.status = PlanStatus::kNoGrasp;
    result.message = os.str();
    result.grasps.clear();
    return;
  }
  for (const Option& o : chosen) {
    Grasp g;
    g.cluster_id = groups[o.region].cluster_id;
    g.angle_index = o.angle_index;
    g.p_CG = Eigen::Vector3d(o.center_m.x, o.center_m.y, o.tip_m);
    g.center_px = cv::Point2d(k.cx + fx * o.center_m.x / o.tip_m, k.cy + k.fy * o.center_m.y / o.tip_m);
    g.angle_deg = o.angle_deg;
    g.width_m = o.opening_m;
    g.width_px = o.opening_m * fx / o.top_m;
    g.reach_depth_m = o.tip_m;
    g.R_CG = GraspRotation(o.angle_deg);
    g.score = o.score + (best_effort ? 1.0 : 0.0);
    g.terms = o.terms;
    DBP_CHECK(g.p_CG.allFinite() && std::isfinite(g.width_m) && std::isfinite(g.score));
    result.grasps.push_back(g);
  }
  result.status = PlanStatus::kOk;
  result.message.clear();
  if (best_effort) {
    std::ostringstream os;
    os << "best effort: no candidate passed the checks of a firm grasp (" << oblique
       << " clear ones faced an object edge slanting by more than dbp_plus.max_edge_slant_deg = "
       << po.max_edge_slant_deg << " degrees, " << off_centre
       << " closed off the object's middle by more than dbp_plus.max_off_centre = "
       << po.max_off_centre << " of its half extent";
    if (!last_outline && po.grip_to_outline) {
      os << ", and with neither check no candidate's tips could reach the object's outline, "
            "dbp_plus.grip_to_outline, which was dropped too";
    }
    os << "); the grasps score 1 more";
    result.message = os.str();
  }
}

}  // namespace internal
}  // namespace dbp
