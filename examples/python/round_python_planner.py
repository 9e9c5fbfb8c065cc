"""A grasp planner written in Python, run in the Bullet world: one clutter-removal round on the
table-20 scene, then the same planner beside the built-in DBP in a short sweep.

    PYTHONPATH=build/python python3 examples/python/round_python_planner.py [OUT_DIR]

The planner below is a stand-in for a learned one (a network would take the same depth image and
intrinsics): it grasps the workspace pixel closest to the camera, across the image's v axis. It is
naive on purpose: on table-20, seeds 1-2, its descent hits an object in every attempt
(collision_on_descent, 0 of 6) where DBP lifts 5 of 13, and the summary table shows that side by
side. The sweep writes the files `dbp-sim run` writes into OUT_DIR (default out/python-sweep)."""
import sys

import numpy as np

import dbp
import dbp.sim


def closest_point_planner(depth, intrinsics, mask):
    """(depth [m] float32 (H, W), dbp.Intrinsics, mask uint8 (H, W)) -> dbp.Grasp or None."""
    valid = (depth > 0) & (mask > 0)
    if not valid.any():
        return None
    v, u = np.unravel_index(np.argmin(np.where(valid, depth, np.inf)), depth.shape)
    top = float(depth[v, u])
    return dbp.Grasp.top_down(center_px=(u, v), angle_deg=90.0, width_m=0.07,
                              reach_depth_m=top + 0.02, intrinsics=intrinsics, score=top)


world = dbp.sim.World("table-20", seed=1)
report = world.populate(1)
print(f"table-20 seed 1: {len(world.present_ids())} objects on the table "
      f"({report['settle']['steps']} settle steps)")
result = dbp.sim.run_round(world, dbp.sim.RoundOptions(max_attempts=10), seed=1,
                           planner=closest_point_planner)
print(result.summary())

out = sys.argv[1] if len(sys.argv) > 1 else "out/python-sweep"
sweep = dbp.sim.sweep(scenario="table-20", methods=["dbp"], seeds="1-2", max_attempts=10,
                      jobs=2, planners={"closest-point": closest_point_planner}, out=out)
print(sweep.summary_markdown())
print(f"wrote {out}/ (attempts.jsonl, rounds.jsonl, summary.json, summary.md, plots, run.json)")
