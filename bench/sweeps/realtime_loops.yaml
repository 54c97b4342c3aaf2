# Realtime at 25 Hz on 2 cores with loop closing and objects (issue 16): the loop preset at
# realism 1 with a 25 Hz camera, played at its rate (--mode realtime --preload: frames that
# arrive while the tracker is busy are dropped), with objects, without and with loop closing
# (which adds the loop thread and the global BA thread). Seeds 101-105. Run on a quiet machine
# with --jobs 1 (each cell's simulation runs before its realtime run, never beside it).
# bench/README.md "Realtime at 25 Hz with loop closing":
#   dspslam sweep bench/sweeps/realtime_loops.yaml --out out/sweep-rt-loops --jobs 1
name: realtime-loops
inputs:
  - name: loop-r1-25hz
    sim: loop
    seeds: {first: 101, count: 5}
    sim_args: [--realism, "1", --set, camera.fps=25]
variants:
  - name: objects
    run: [--mode, realtime, --preload, --objects, --detections, "{sequence}/detections/2d",
          --detections-3d, "{sequence}/detections/3d"]
  - name: loops-objects
    run: [--mode, realtime, --preload, --loop-closing, --objects, --detections,
          "{sequence}/detections/2d", --detections-3d, "{sequence}/detections/3d"]
evaluations:
  - traj
  - objects
metrics:
  - traj.ate.translation_m.rmse
  - {key: traj.end_error_m, label: end-point error (m)}
  - {key: run.frames.dropped, label: frames dropped}
  - {key: run.loops_closed, label: loops, better: higher}
  - {key: run.mapping_ms.local_ba.mean, label: local BA mean (ms)}
  - {key: run.objects.keyframe_ba_latency_frames.mean, label: keyframe BA latency (frames)}
  - {key: run.objects.keyframe_ba_latency_frames.max, label: keyframe BA latency max (frames)}
  - objects.overall.recall
  - objects.overall.position_error_m.median
timeout: 3600
