# The honest simulator's table (issue 15): SLAM with and without objects on demo, fisheye, loop,
# queue and city at realism 0, 1 and 2, seeds 101-105 (no threshold was tuned on them), offline
# mode. Cheap presets first (and the city before the fisheye), so a sweep stopped early has
# whole rows. bench/README.md "Sweep: every preset at every realism level":
#   dspslam sweep bench/sweeps/issue15_table.yaml --out out/sweep-issue15 --jobs 2
name: issue15-table
inputs:
  - {name: queue-r0, sim: queue, seeds: {first: 101, count: 5}}
  - {name: queue-r1, sim: queue, seeds: {first: 101, count: 5}, sim_args: [--realism, "1"]}
  - {name: queue-r2, sim: queue, seeds: {first: 101, count: 5}, sim_args: [--realism, "2"]}
  - {name: demo-r0, sim: demo, seeds: {first: 101, count: 5}}
  - {name: demo-r1, sim: demo, seeds: {first: 101, count: 5}, sim_args: [--realism, "1"]}
  - {name: demo-r2, sim: demo, seeds: {first: 101, count: 5}, sim_args: [--realism, "2"]}
  - {name: loop-r0, sim: loop, seeds: {first: 101, count: 5}}
  - {name: loop-r1, sim: loop, seeds: {first: 101, count: 5}, sim_args: [--realism, "1"]}
  - {name: loop-r2, sim: loop, seeds: {first: 101, count: 5}, sim_args: [--realism, "2"]}
  - {name: city-r0, sim: city, seeds: {first: 101, count: 5}}
  - {name: city-r1, sim: city, seeds: {first: 101, count: 5}, sim_args: [--realism, "1"]}
  - {name: city-r2, sim: city, seeds: {first: 101, count: 5}, sim_args: [--realism, "2"]}
  - {name: fisheye-r0, sim: fisheye, seeds: {first: 101, count: 5}}
  - {name: fisheye-r1, sim: fisheye, seeds: {first: 101, count: 5}, sim_args: [--realism, "1"]}
  - {name: fisheye-r2, sim: fisheye, seeds: {first: 101, count: 5}, sim_args: [--realism, "2"]}
variants:
  - name: slam
    evaluations: [traj]
  - name: objects
    run: [--objects, --detections, "{sequence}/detections/2d",
          --detections-3d, "{sequence}/detections/3d"]
evaluations: [traj, objects]
metrics:
  - traj.ate.translation_m.rmse
  - {key: traj.ate.rmse_percent_of_path, label: ATE (% of path)}
  - traj.kitti_drift.t_rel_percent
  - {key: traj.kitti_drift.r_rel_deg_per_100m, label: r_rel (deg/100 m)}
  - {key: traj.displacement_ratio, label: start-to-end ratio, better: one}
  - run.tracked_fraction
  - {key: run.segments, label: segments}
  - objects.overall.recall
  - objects.overall.position_error_m.median
  - objects.overall.chamfer_percent.median
timeout: 3600
