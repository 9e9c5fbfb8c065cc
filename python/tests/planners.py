"""A small planner written in Python (numpy only), used by the tests in-process and as an
external planner command (external_planner.py): it grasps the workspace pixel closest to the
camera, closing along the image's v axis."""
import numpy as np

import dbp

WIDTH_M = 0.07  # opening [m]
BELOW_TOP_M = 0.02  # the finger tips go this far below the closest reading [m]


def nearest_point_planner(depth, intrinsics, mask):
    valid = (depth > 0) & np.isfinite(depth) & (mask > 0)
    if not valid.any():
        return None
    masked = np.where(valid, depth, np.inf)
    v, u = np.unravel_index(np.argmin(masked), masked.shape)
    z = float(depth[v, u]) + BELOW_TOP_M
    return dbp.Grasp.top_down(center_px=(float(u), float(v)), angle_deg=90.0, width_m=WIDTH_M,
                              reach_depth_m=z, intrinsics=intrinsics, score=float(depth[v, u]))
