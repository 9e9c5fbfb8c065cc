"""Plans grasps on the bundled real frame of a cluttered bin (fixtures/examples/arc-bin) and draws
them: the same plan and picture as `dbp plan ... --overlay` in ci/quickstart.sh.

    PYTHONPATH=build/python python3 examples/python/plan_arc_overlay.py [OUT_DIR]

Writes OUT_DIR/overlay.png (default out/example-python) and OUT_DIR/plan.json, and prints the
grasps."""
import pathlib
import sys

import dbp

root = pathlib.Path(__file__).resolve().parents[2]
frame = root / "fixtures" / "examples" / "arc-bin"
out = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "out/example-python")
out.mkdir(parents=True, exist_ok=True)

scale = 0.0001  # metres per unit of these 16-bit PNGs
depth = dbp.load_depth(frame / "depth.png", scale)  # float32 (480, 640) metres
background = dbp.load_depth(frame / "background.png", scale)
intrinsics = dbp.load_intrinsics(frame / "intrinsics.txt")

result = dbp.plan(depth, intrinsics, roi=(150, 80, 500, 470), background=background, top=3)
print(result)
for i, g in enumerate(result.grasps):
    u, v = g.center_px
    print(f"#{i}: centre ({u:.1f}, {v:.1f}) px, angle {g.angle_deg:.1f} deg, opening "
          f"{1000 * g.width_m:.1f} mm, reach {g.reach_depth_m:.3f} m, e = {g.score:.4g}")
print("timing [ms]:", {k: round(v, 2) for k, v in result.timing_ms.items()})

dbp.save_png(out / "overlay.png", dbp.draw_overlay(depth, intrinsics, result, top_n=3))
(out / "plan.json").write_text(result.to_json())
print(f"wrote {out / 'overlay.png'} and {out / 'plan.json'}")
