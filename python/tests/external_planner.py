"""planners.nearest_point_planner as an external planner command for dbp-sim:
    python3 external_planner.py {depth_npy} {intrinsics} {mask} {out}
It reads the files the sim writes and writes the JSON `dbp plan --json` writes."""
import sys

import dbp
import planners

depth_path, intrinsics_path, mask_path, out_path = sys.argv[1:5]
depth = dbp.load_depth(depth_path)
intrinsics = dbp.load_intrinsics(intrinsics_path)
mask = dbp.load_mask(mask_path)
grasp = planners.nearest_point_planner(depth, intrinsics, mask)
result = dbp.PlanResult.from_grasps([] if grasp is None else [grasp], method="dbp")
with open(out_path, "w") as f:
    f.write(result.to_json())
sys.exit(0 if grasp is not None else 3)
