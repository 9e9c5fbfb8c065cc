#!/usr/bin/env bash
# Quick start: install the dependencies, build, and run the main job on built-in defaults: a
# short sweep of all three planners (Random, PCA, DBP) on the table-20 scenario, seeds 1-3, in the
# Bullet world. Prints the summary table (grasp success with 95 % intervals, declutter rate,
# failure taxonomy, times) and writes out/quickstart/ (attempts.jsonl, rounds.jsonl, summary.json,
# summary.md, run.json and the PNG plots). Then plans once on the bundled real depth frame and
# writes out/example/overlay.png.
set -euo pipefail
cd "$(dirname "$0")/.."
bash ci/install-deps.sh
bash ci/build.sh
jobs=$(nproc 2>/dev/null || echo 2)
build/bin/dbp-sim run --scenario table-20 --method random --method pca --method dbp \
  --seeds 1-3 --jobs "$jobs" --out out/quickstart
echo
example=fixtures/examples/arc-bin
mkdir -p out/example
build/bin/dbp plan \
  --depth "$example/depth.png" --depth-scale 0.0001 \
  --intrinsics "$example/intrinsics.txt" \
  --background "$example/background.png" \
  --roi 150,80,500,470 --top 3 \
  --overlay out/example/overlay.png --json out/example/plan.json
echo "sweep: out/quickstart/summary.md and out/quickstart/*.png   real frame: out/example/overlay.png"
