# Global BA after a loop (issue 16): loop closing with the pose graph alone (--no-global-ba)
# against the pose graph followed by the global BA (the default), without and with objects,
# seeds 101-105, offline, realism 1, on the two loop-closing inputs of loop_closing.yaml.
# bench/README.md "Global BA after a loop":
#   dspslam sweep bench/sweeps/global_ba.yaml --out out/sweep-gba --jobs 1
name: global-ba
inputs:
  - {name: loop-r1, sim: loop, seeds: {first: 101, count: 5}, sim_args: [--realism, "1"]}
  - name: city-loops-r1
    sim: city
    seeds: {first: 101, count: 5}
    sim_args: [--set, "route.nodes=0,1;2,1;2,3;0,3;0,1;2,1;4,1;4,3;2,3;0,3;0,1;2,1",
               --realism, "1"]
variants:
  - name: pose-graph
    run: [--loop-closing, --no-global-ba]
  - name: global-ba
    run: [--loop-closing]
  - name: pose-graph-objects
    run: [--loop-closing, --no-global-ba, --objects, --detections, "{sequence}/detections/2d",
          --detections-3d, "{sequence}/detections/3d"]
    evaluations: &objects_evals
      - traj
      - objects
      - {name: loops, args: [--gt, "{sequence}/groundtruth/poses_tum.txt", --stats, "{run}/stats.json"]}
  - name: global-ba-objects
    run: [--loop-closing, --objects, --detections, "{sequence}/detections/2d",
          --detections-3d, "{sequence}/detections/3d"]
    evaluations: *objects_evals
evaluations:
  - traj
  - {name: loops, args: [--gt, "{sequence}/groundtruth/poses_tum.txt", --stats, "{run}/stats.json"]}
metrics:
  - traj.ate.translation_m.rmse
  - {key: traj.end_error_m, label: end-point error (m)}
  - {key: loops.true_loops, label: true loops, better: higher}
  - {key: loops.false_loops, label: false loops}
  - objects.overall.recall
  - {key: objects.overall.duplicates, label: duplicates}
  - objects.overall.position_error_m.median
timeout: 3600
