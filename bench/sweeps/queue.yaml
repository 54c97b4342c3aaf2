# The queue preset (the real KITTI clip's situation: the ego creeping in slow traffic) at realism
# 0, 1 and 2, seeds 101-105, sync mode as the real clip's figures: without masks (the moving
# vehicles anchor tracking), with the movable masks of the simulated 2D detections, and with
# objects on top of the masks. bench/README.md "Sweep: the queue":
#   dspslam sweep bench/sweeps/queue.yaml --out out/sweep-queue
name: queue
inputs:
  - {name: queue-r0, sim: queue, seeds: {first: 101, count: 5}}
  - {name: queue-r1, sim: queue, seeds: {first: 101, count: 5}, sim_args: [--realism, "1"]}
  - {name: queue-r2, sim: queue, seeds: {first: 101, count: 5}, sim_args: [--realism, "2"]}
variants:
  - name: no-masks
    run: [--sync]
    evaluations: [traj]
  - name: masks
    run: [--sync, --movable-masks, "{sequence}/detections/2d"]
    evaluations: [traj]
  - name: masks-objects
    run: [--sync, --movable-masks, "{sequence}/detections/2d", --objects, --detections,
          "{sequence}/detections/2d", --detections-3d, "{sequence}/detections/3d"]
evaluations: [traj, objects]
metrics:
  - traj.ate.translation_m.rmse
  - {key: traj.displacement_ratio, label: start-to-end ratio, better: one}
  - traj.kitti_drift.t_rel_percent
  - {key: traj.kitti_drift.r_rel_deg_per_100m, label: r_rel (deg/100 m)}
  - run.tracked_fraction
  - {key: run.segments, label: segments}
  - objects.overall.recall
  - objects.overall.position_error_m.median
  - objects.overall.chamfer_percent.median
timeout: 1800
