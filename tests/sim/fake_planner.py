#!/usr/bin/env python3
"""A fake external planner for the tests: writes one kind of answer, good or malformed.

Usage: fake_planner.py MODE INTRINSICS_JSON OUT_JSON

Its grasp lies 10 px right and 5 px below the principal point at 0.6 m, closing at 157.5 degrees,
with position_m back-projected through the intrinsics, so that "good" is consistent. Modes:
good, transposed (rotation written as R_GC), off-position (10 mm across the optical axis),
off-depth (position z 5 mm from reach_depth_m), missing-center, many-problems, not-json,
no-grasp (exit 3), flood (writes to stdout without end), big-out (a 200 kB answer),
sleep-N (sleeps N seconds, then good).
"""
import json
import math
import sys
import time


def grasp(k):
    u, v, z, angle = k["cx"] + 10.0, k["cy"] + 5.0, 0.6, 157.5
    a = math.radians(angle)
    c, s = math.cos(a), math.sin(a)
    # Columns: x_G = (c, s, 0), y_G = z_G x x_G = (-s, c, 0), z_G = (0, 0, 1); written by rows.
    rotation = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    return {"center_px": [u, v], "angle_deg": angle, "width_px": 40.0, "width_m": 0.05,
            "reach_depth_m": z,
            "position_m": [(u - k["cx"]) * z / k["fx"], (v - k["cy"]) * z / k["fy"], z],
            "rotation": rotation}


def main():
    mode, intrinsics, out = sys.argv[1], sys.argv[2], sys.argv[3]
    with open(intrinsics) as f:
        k = json.load(f)
    g = grasp(k)
    code = 0
    if mode.startswith("sleep-"):
        time.sleep(float(mode[len("sleep-"):]))
        mode = "good"
    if mode == "transposed":
        g["rotation"] = [list(row) for row in zip(*g["rotation"])]
    elif mode == "off-position":
        g["position_m"][0] += 0.010
    elif mode == "off-depth":
        g["position_m"][2] += 0.005
    elif mode == "missing-center":
        del g["center_px"]
    elif mode == "many-problems":
        g["center_px"] = "x"
        g["width_m"] = None
        g["rotation"] = g["rotation"][:2]
    elif mode == "flood":
        line = "x" * 1023 + "\n"
        while True:
            sys.stdout.write(line)
    answer = {"status": "ok", "grasps": [g]}
    if mode == "no-grasp":
        answer = {"status": "no_grasp", "message": "nothing here", "grasps": []}
        code = 3
    with open(out, "w") as f:
        if mode == "not-json":
            f.write("{not json")
        elif mode == "big-out":
            f.write(json.dumps(answer) + " " * 200000)
        else:
            json.dump(answer, f)
    sys.exit(code)


if __name__ == "__main__":
    main()
