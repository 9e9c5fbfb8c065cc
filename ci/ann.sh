#!/usr/bin/env bash
# The ANN baseline's own CI run (docs/ann.md): installs LibTorch (Debian's libtorch-dev) if
# missing, builds with -DDBP_BUILD_ANN=ON into build-ann/ (BUILD_DIR overrides) and runs the tests
# that involve the ANN, its benchmark once, and the plan-time benchmark. Not part of the default
# CI run: with the option on every test program links LibTorch, whose loading costs each of the
# ~730 test processes seconds on a loaded 2-core machine (docs/ann.md, "Measured costs").
set -euo pipefail
cd "$(dirname "$0")/.."
build_dir=${BUILD_DIR:-build-ann}
if [ "$(id -u)" -ne 0 ]; then SUDO=sudo; else SUDO=; fi
if ! dpkg-query -W -f='${Status}' libtorch-dev 2>/dev/null | grep -q "install ok installed"; then
  echo "ann: installing libtorch-dev"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -q
  $SUDO apt-get install -y -q --no-install-recommends libtorch-dev
fi
bash ci/install-deps.sh
start=$(date +%s)
cmake -S . -B "$build_dir" -DCMAKE_BUILD_TYPE="${BUILD_TYPE:-Release}" -DDBP_BUILD_ANN=ON \
  -DDBP_BUILD_PYTHON=OFF ${CMAKE_ARGS:-}
targets=(ann_test ann_dataset_test ann_train_test cli_test train_cli_test planner_test
         sim_cli_test sim_dataset_test ann_benchmark)
cmake --build "$build_dir" -j "$(nproc)" --target "${targets[@]}"
built=$(date +%s)
ctest --test-dir "$build_dir" --output-on-failure -j "$(nproc)" \
  -R '^(Ann|ShippedModel|TrainCli|OracleAntipodalGrasps|Method\.|CliTest\.(Ann|BadOptionValues)|SimCliTest\.Ann|ann_benchmark)'
"$build_dir/bin/ann_benchmark" --benchmark_min_time=1 --benchmark_repetitions=3 \
  --benchmark_report_aggregates_only=true
echo "ann: build $((built - start)) s, tests and benchmark $(( $(date +%s) - built )) s"
