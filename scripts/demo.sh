#!/usr/bin/env bash
# Sets up, builds and runs the demo on the embedded default (the README's first command):
# generates the simulator's `demo` sequence (20 s of a street block, pinhole camera + LiDAR,
# ground truth, simulated detections; seed 1), runs SLAM with objects on it, and evaluates the
# trajectory and the objects against the ground truth.
# Variables: BUILD_DIR (build), OUT (out/demo), PRESET (demo), SEED (1), MODE (offline).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
BUILD_DIR=${BUILD_DIR:-build}
OUT=${OUT:-out/demo}
PRESET=${PRESET:-demo}
SEED=${SEED:-1}
MODE=${MODE:-offline}
DSPSLAM="$BUILD_DIR/apps/dspslam/dspslam"
SEQ="$OUT/sequence_${PRESET}_${SEED}"
mkdir -p "$OUT"
if [ ! -f "$SEQ/sequence.yaml" ]; then
  echo "[demo] generating the '$PRESET' sequence (seed $SEED) into $SEQ"
  "$DSPSLAM" sim --preset "$PRESET" --seed "$SEED" --out "$SEQ" --overwrite
else
  echo "[demo] reusing $SEQ"
fi
echo "[demo] dspslam run ($MODE, objects from the simulated 2D and 3D detections)"
"$DSPSLAM" run --sequence "$SEQ" --out "$OUT/run" --mode "$MODE" --objects \
  --detections "$SEQ/detections/2d" --detections-3d "$SEQ/detections/3d"
echo "[demo] trajectory against the ground truth (SE3 alignment)"
"$DSPSLAM" eval traj --gt "$SEQ/groundtruth/poses_tum.txt" --est "$OUT/run/trajectory.tum" \
  --align se3 --json "$OUT/eval_traj.json"
echo "[demo] objects against the ground truth"
"$DSPSLAM" eval objects --gt "$SEQ" --est "$OUT/run" --json "$OUT/eval_objects.json"
echo "[demo] results in $OUT/run (trajectory, keyframes, map points, objects.json, meshes/, stats.json)"
echo "[demo] and $OUT/eval_traj.json, $OUT/eval_objects.json"
