# Loop closing (issue 16): SLAM and SLAM with objects, each without and with --loop-closing, seeds 101-105 (no threshold was
# tuned on them; the loop closer's were set on loop seed 1), offline mode, at realism 1 (the
# honest world's typical rig) on
#   - loop: the 420 m loop preset, which ends where it started (one revisit);
#   - city-loops: the city preset (5 x 5 blocks) on a 2 km route that drives one block twice
#     and passes three more streets again in the same direction, so a forward camera can
#     recognise them (the city preset's own route revisits mostly in the opposite direction).
# bench/README.md "Loop closing":
#   dspslam sweep bench/sweeps/loop_closing.yaml --out out/sweep-loops --jobs 1
name: loop-closing
inputs:
  - {name: loop-r1, sim: loop, seeds: {first: 101, count: 5}, sim_args: [--realism, "1"]}
  - name: city-loops-r1
    sim: city
    seeds: {first: 101, count: 5}
    sim_args: [--set, "route.nodes=0,1;2,1;2,3;0,3;0,1;2,1;4,1;4,3;2,3;0,3;0,1;2,1",
               --realism, "1"]
variants:
  - name: slam
  - name: loops
    run: [--loop-closing]
  - name: objects
    run: [--objects, --detections, "{sequence}/detections/2d",
          --detections-3d, "{sequence}/detections/3d"]
    evaluations: [traj, objects]
  - name: loops-objects
    run: [--loop-closing, --objects, --detections, "{sequence}/detections/2d",
          --detections-3d, "{sequence}/detections/3d"]
    evaluations:
      - traj
      - objects
      - {name: loops, args: [--gt, "{sequence}/groundtruth/poses_tum.txt", --stats, "{run}/stats.json"]}
evaluations:
  - traj
  - {name: loops, args: [--gt, "{sequence}/groundtruth/poses_tum.txt", --stats, "{run}/stats.json"]}
metrics:
  - traj.ate.translation_m.rmse
  - {key: traj.end_error_m, label: end-point error (m)}
  - {key: loops.true_loops, label: true loops, better: higher}
  - {key: loops.false_loops, label: false loops}
  - {key: loops.revisits.same_direction, label: revisits, better: higher}
  - {key: loops.revisits.same_direction_detected, label: revisits found, better: higher}
  - run.tracked_fraction
  - {key: run.segments, label: segments}
  - objects.overall.recall
  - {key: objects.overall.duplicates, label: duplicates}
  - objects.overall.position_error_m.median
timeout: 3600
