#!/usr/bin/env bash
# Save -> load -> localise a second drive of the same route (issue 16, bench/README.md
# "A second drive in a saved map"). Per seed: the loop preset at realism 1 is mapped with loop
# closing and saved; a second drive of the same world (same seed: same streets, buildings and
# parked cars) at another speed and start point is localised in the saved map; the error is
# measured in the map's frame (`eval traj --align-like`: the alignment of the mapping run).
#   bench/tools/second_drive.sh OUT_DIR [SEEDS...]   (default seeds 101-105; DSPSLAM=binary)
# SECOND_DRIVE_ARGS replaces the second drive's simulator options (default: another speed and
# start point, realism 1); e.g. SECOND_DRIVE_ARGS="--realism 2" drives the same route with the
# poor rig (calibration errors, motion blur, dropped frames) in the realism-1 map.
set -euo pipefail
out=${1:?usage: second_drive.sh OUT_DIR [SEEDS...]}
shift
seeds=("$@")
[ ${#seeds[@]} -gt 0 ] || seeds=(101 102 103 104 105)
bin=${DSPSLAM:-build/apps/dspslam/dspslam}
second=${SECOND_DRIVE_ARGS:---realism 1 --set route.cruise_speed=7 --set route.start_fraction=0.2}
mkdir -p "$out"
for s in "${seeds[@]}"; do
  d1=$out/drive1-s$s d2=$out/drive2-s$s
  [ -f "$d1/sequence.yaml" ] || "$bin" sim --preset loop --seed "$s" --realism 1 --out "$d1" --overwrite --quiet
  # shellcheck disable=SC2086
  [ -f "$d2/sequence.yaml" ] || "$bin" sim --preset loop --seed "$s" $second --out "$d2" --overwrite --quiet
  "$bin" run --sequence "$d1" --out "$out/map-s$s" --loop-closing --save-map "$out/map-s$s.dspmap" --quiet
  "$bin" run --sequence "$d2" --out "$out/loc-s$s" --load-map "$out/map-s$s.dspmap" --localize-only \
    --save-map "$out/map-after-s$s.dspmap" --quiet
  cmp -s "$out/map-s$s.dspmap" "$out/map-after-s$s.dspmap" && same=yes || same=NO
  "$bin" eval traj --gt "$d2/groundtruth/poses_tum.txt" --est "$out/loc-s$s/trajectory.tum" \
    --align-like "$out/map-s$s/trajectory.tum" "$d1/groundtruth/poses_tum.txt" \
    --json "$out/loc-s$s/eval_traj.json" > /dev/null
  "$bin" eval traj --gt "$d1/groundtruth/poses_tum.txt" --est "$out/map-s$s/trajectory.tum" \
    --json "$out/map-s$s/eval_traj.json" > /dev/null
  python3 - "$out" "$s" "$same" <<'PY'
import json, sys
out, s, same = sys.argv[1:4]
m = json.load(open(f"{out}/map-s{s}/eval_traj.json"))
l = json.load(open(f"{out}/loc-s{s}/eval_traj.json"))
st = json.load(open(f"{out}/loc-s{s}/stats.json"))["frames"]
print(f"seed {s}: map ATE {m['ate']['translation_m']['rmse']:.3f} m; second drive localised "
      f"{st['tracked']}/{st['fed']} frames ({st['lost']} lost), error in the map frame rmse "
      f"{l['ate']['translation_m']['rmse']:.3f} m, max {l['ate']['translation_m']['max']:.3f} m; "
      f"map unchanged: {same}", flush=True)
PY
done
