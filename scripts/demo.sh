#!/usr/bin/env bash
# Sets up, builds and runs the demo on the embedded default data (the README's first command).
# Until the full pipeline lands, the demo evaluates the bundled example trajectories:
# an estimate in its own frame and scale against ground truth, aligned with Sim(3).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
BUILD_DIR=${BUILD_DIR:-build}
OUT=${OUT:-out/demo}
mkdir -p "$OUT"
echo "[demo] dspslam eval traj on tests/data/example_{gt,est}.tum (Sim(3) alignment)"
"$BUILD_DIR/apps/dspslam/dspslam" eval traj \
  --gt tests/data/example_gt.tum --est tests/data/example_est.tum \
  --align sim3 --json "$OUT/eval_traj.json"
echo "[demo] wrote $OUT/eval_traj.json"
