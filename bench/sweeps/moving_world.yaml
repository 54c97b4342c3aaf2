# Issue 17, moving objects in tracking without a detector: the tracker before the change (the
# last frame's depth points in full in every frame, no motion check), with the depth points left
# out of frames with enough map points (bridge), with the motion check on top, and the default
# (the depth points kept there with 4 times their noise, and the motion check). The
# queue (the ego creeping in traffic, the real KITTI clip's situation), the demo and the
# fisheye at realism 1, seeds 101-105 (no threshold tuned on them), sync mode, no masks.
# bench/README.md "Moving objects in tracking":
#   dspslam sweep bench/sweeps/moving_world.yaml --out out/sweep-moving --jobs 2
name: moving-world
inputs:
  - {name: queue-r1, sim: queue, seeds: {first: 101, count: 5}, sim_args: [--realism, "1"]}
  - {name: demo-r1, sim: demo, seeds: {first: 101, count: 5}, sim_args: [--realism, "1"]}
  - {name: fisheye-r1, sim: fisheye, seeds: {first: 101, count: 5}, sim_args: [--realism, "1"]}
variants:
  - name: before
    run: [--sync, --no-motion-check, --depth-points, always]
  - name: bridge
    run: [--sync, --no-motion-check, --depth-points, bridge]
  - name: motion-check
    run: [--sync, --depth-points, bridge]
  - name: default
    run: [--sync]
evaluations: [traj]
metrics:
  - traj.ate.translation_m.rmse
  - {key: traj.displacement_ratio, label: start-to-end ratio, better: one}
  - traj.kitti_drift.t_rel_percent
  - run.tracked_fraction
  - {key: run.segments, label: segments}
timeout: 1800
