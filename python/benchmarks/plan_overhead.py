"""What a dbp.plan call costs beyond the C++ plan: wall time of the Python call minus the plan's
own "total" (measured inside dbp::Plan), on the bundled ARC frame, for float32, float64 and
uint16 input and for the result's to_json() and diagnostics arrays.

    PYTHONPATH=build/python python3 python/benchmarks/plan_overhead.py [REPEATS]

Prints the median and 90th percentile [ms] of each over REPEATS calls (default 200)."""
import pathlib
import statistics
import sys
import time

import numpy as np

import dbp

repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 200
arc = pathlib.Path(__file__).resolve().parents[2] / "fixtures" / "examples" / "arc-bin"
depth = dbp.load_depth(arc / "depth.png", 0.0001)
background = dbp.load_depth(arc / "background.png", 0.0001)
k = dbp.load_intrinsics(arc / "intrinsics.txt")
roi = (150, 80, 500, 470)
units = np.round(depth / 0.0001).astype(np.uint16)


def measure(name, call):
    call()  # warm up
    wall, inside = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        r = call()
        wall.append((time.perf_counter() - t0) * 1e3)
        inside.append(r.timing_ms["total"])
    over = sorted(w - i for w, i in zip(wall, inside))
    print(f"{name:<34} call {statistics.median(wall):7.3f} ms   C++ plan "
          f"{statistics.median(inside):7.3f} ms   overhead median {statistics.median(over):6.3f}"
          f" ms, p90 {over[int(0.9 * (len(over) - 1))]:6.3f} ms")


print(f"ARC frame 640x480, {repeats} calls each")
measure("float32 (shared, no copy)", lambda: dbp.plan(depth, k, roi=roi, background=background))
measure("float64 (converted)", lambda: dbp.plan(depth.astype(np.float64), k, roi=roi,
                                                background=background))
measure("uint16 + depth_scale (converted)", lambda: dbp.plan(units, k, roi=roi, depth_scale=0.0001,
                                                             background=background))
measure("float32 + to_json()", lambda: (lambda r: (r.to_json(), r)[1])(
    dbp.plan(depth, k, roi=roi, background=background)))
measure("float32 + labels, ddi, kept_mask", lambda: (lambda r: (r.labels, r.ddi, r.kept_mask, r)[3])(
    dbp.plan(depth, k, roi=roi, background=background)))
