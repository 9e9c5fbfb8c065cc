// Plan() for Method::kAnn: the network's best cells become grasps.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <sstream>
#include <tuple>

#include "ann_internal.h"
#include "dbp/check.h"
#include "dbp_plus_internal.h"

namespace dbp::internal {
namespace {

using Clock = std::chrono::steady_clock;
double MsSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

// The smallest reading of the cell (r, c) and its 8 neighbours (the top under the grasp
// centre), or 0 if none.
float TopDepth(const cv::Mat& depth_m, int r, int c) {
  float top = 0.0f;
  const int v0 = std::max(0, (r - 1) * kAnnStride), v1 = std::min(depth_m.rows, (r + 2) * kAnnStride);
  const int u0 = std::max(0, (c - 1) * kAnnStride), u1 = std::min(depth_m.cols, (c + 2) * kAnnStride);
  for (int v = v0; v < v1; ++v) {
    const float* row = depth_m.ptr<float>(v);
    for (int u = u0; u < u1; ++u) {
      if (IsValidDepth(row[u]) && (top == 0.0f || row[u] < top)) top = row[u];
    }
  }
  return top;
}

}  // namespace

void PlanAnn(const cv::Mat& depth_m, const PlanInput& input, const PlannerOptions& options,
             PlanResult& result) {
  const AnnOptions& ann = options.ann;
  if (!AnnAvailable()) {
    throw std::invalid_argument("method ann: this build has no ANN (configure with "
                                "-DDBP_BUILD_ANN=ON and LibTorch installed, see README)");
  }
  if (!ann.model) {
    throw std::invalid_argument("ann.model: method ann needs a model (dbp plan --model FILE, "
                                "dbp-sim run --ann-model FILE)");
  }
  auto t = Clock::now();
  const AnnInput prepared = PrepareAnnInput(depth_m, input.workspace);
  result.timing_ms["ann_input"] = MsSince(t);
  if (prepared.num_valid == 0) {
    result.status = PlanStatus::kNoGrasp;
    result.message = "no valid depth reading inside the workspace";
    return;
  }
  t = Clock::now();
  const AnnMaps maps = ann.model->Predict(prepared);
  result.timing_ms["ann_network"] = MsSince(t);

  t = Clock::now();
  // Cells whose centre pixel is a reading inside the workspace, best quality first.
  struct Cell {
    int r, c;
    float q;
  };
  std::vector<Cell> cells;
  const int rows = std::min(maps.quality.rows, (depth_m.rows + kAnnStride - 1) / kAnnStride);
  const int cols = std::min(maps.quality.cols, (depth_m.cols + kAnnStride - 1) / kAnnStride);
  for (int r = 0; r < rows; ++r) {
    const float* q = maps.quality.ptr<float>(r);
    for (int c = 0; c < cols; ++c) {
      const int u = std::min(depth_m.cols - 1, c * kAnnStride + kAnnStride / 2);
      const int v = std::min(depth_m.rows - 1, r * kAnnStride + kAnnStride / 2);
      if (q[c] >= ann.min_quality && prepared.valid.at<float>(v, u) > 0.0f) {
        cells.push_back({r, c, q[c]});
      }
    }
  }
  // Best first, ties in row-major order. Only the first ones are usually needed: sort a head,
  // and the rest only if the head runs out.
  const auto better = [](const Cell& a, const Cell& b) {
    return a.q != b.q ? a.q > b.q : std::tie(a.r, a.c) < std::tie(b.r, b.c);
  };
  const std::size_t head = std::min(cells.size(), static_cast<std::size_t>(64 * ann.max_grasps));
  std::partial_sort(cells.begin(), cells.begin() + static_cast<std::ptrdiff_t>(head), cells.end(), better);
  int num_avoided = 0;
  const double fx = input.intrinsics.fx;
  for (std::size_t i = 0; i < cells.size(); ++i) {
    if (static_cast<int>(result.grasps.size()) >= ann.max_grasps) break;
    if (i == head) std::sort(cells.begin() + static_cast<std::ptrdiff_t>(head), cells.end(), better);
    const Cell& cell = cells[i];
    const cv::Point2d centre((cell.c + 0.5) * kAnnStride - 0.5, (cell.r + 0.5) * kAnnStride - 0.5);
    bool near = false;
    for (const Grasp& g : result.grasps) {
      near |= std::hypot(g.center_px.x - centre.x, g.center_px.y - centre.y) < ann.separation_px;
    }
    if (near) continue;
    const float top = TopDepth(depth_m, cell.r, cell.c);
    if (top <= 0.0f) continue;
    Grasp g;
    g.center_px = centre;
    const double angle =
        0.5 * std::atan2(maps.sin2.at<float>(cell.r, cell.c), maps.cos2.at<float>(cell.r, cell.c)) *
        180.0 / M_PI;
    g.angle_deg = std::fmod(angle + 180.0, 180.0);
    if (g.angle_deg >= 180.0) g.angle_deg = 0.0;
    g.width_m = std::clamp(static_cast<double>(maps.width.at<float>(cell.r, cell.c)) * kAnnWidthScaleM,
                           ann.min_opening_m, ann.max_opening_m);
    g.width_px = fx * g.width_m / top;
    g.reach_depth_m = top + ann.grip_depth_m;
    g.p_CG = BackProject(input.intrinsics, g.center_px, g.reach_depth_m);
    if (InAvoidPlace(input.avoid, g.p_CG)) {
      ++num_avoided;
      continue;
    }
    g.R_CG = GraspRotation(g.angle_deg);
    g.score = 1.0 - cell.q;
    g.cluster_id = static_cast<int>(result.grasps.size()) + 1;
    DBP_CHECK(g.p_CG.allFinite() && std::isfinite(g.width_px));
    result.grasps.push_back(g);
  }
  result.timing_ms["ann_grasps"] = MsSince(t);
  if (result.grasps.empty()) {
    std::ostringstream os;
    if (cells.empty()) {
      os << "the network rates no cell of the workspace at quality >= ann.min_quality = "
         << ann.min_quality;
    } else {
      os << "every one of the " << cells.size() << " cells at quality >= " << ann.min_quality
         << " lies in one of the " << input.avoid.size() << " places to avoid (" << num_avoided
         << " skipped) or has no reading around it";
    }
    result.status = PlanStatus::kNoGrasp;
    result.message = os.str();
    return;
  }
  result.status = PlanStatus::kOk;
}

}  // namespace dbp::internal
