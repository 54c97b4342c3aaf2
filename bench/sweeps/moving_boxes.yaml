# Issue 17, the object layer's moving objects in tracking (`run --moving-boxes`): the queue at
# realism 1, seeds 101-105, sync mode, objects from the simulated 2D and 3D detections, with the
# tracker before issue 17 (last-frame depth points always, no motion check) and the present one,
# each without and with the boxes. bench/README.md "Moving objects in tracking":
#   dspslam sweep bench/sweeps/moving_boxes.yaml --out out/sweep-moving-boxes --jobs 2
name: moving-boxes
inputs:
  - {name: queue-r1, sim: queue, seeds: {first: 101, count: 5}, sim_args: [--realism, "1"]}
variants:
  - name: before
    run: [--sync, --no-motion-check, --depth-points, always, --objects, --detections,
          "{sequence}/detections/2d", --detections-3d, "{sequence}/detections/3d"]
  - name: before-boxes
    run: [--sync, --no-motion-check, --depth-points, always, --objects, --detections,
          "{sequence}/detections/2d", --detections-3d, "{sequence}/detections/3d", --moving-boxes]
  - name: now
    run: [--sync, --objects, --detections, "{sequence}/detections/2d", --detections-3d,
          "{sequence}/detections/3d"]
  - name: now-boxes
    run: [--sync, --objects, --detections, "{sequence}/detections/2d", --detections-3d,
          "{sequence}/detections/3d", --moving-boxes]
evaluations: [traj, objects]
metrics:
  - traj.ate.translation_m.rmse
  - {key: traj.displacement_ratio, label: start-to-end ratio, better: one}
  - {key: run.segments, label: segments}
  - objects.overall.recall
  - objects.overall.position_error_m.median
timeout: 1800
