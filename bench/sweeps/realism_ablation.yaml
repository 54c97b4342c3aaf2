# Which imperfection costs the most: each group of realism 1's values alone on top of the ideal
# world (realism 0), demo preset, seeds 101-105, without objects. bench/README.md:
#   dspslam sweep bench/sweeps/realism_ablation.yaml --out out/sweep-realism-ablation
name: realism-ablation
inputs:
  - name: lidar
    sim: demo
    seeds: {first: 101, count: 5}
    sim_set: {lidar.range_noise_per_100m: 0.03, lidar.incidence_noise: 0.01,
              lidar.beam_elevation_error_deg: 0.03, lidar.beam_azimuth_error_deg: 0.03,
              lidar.dark_range_m: 40, lidar.dropout: 0.01}
  - name: camera
    sim: demo
    seeds: {first: 101, count: 5}
    sim_set: {render.noise_sigma: 1.0, render.full_well: 32700, render.vignetting: 0.3,
              render.rolling_shutter_s: 0.015, render.auto_exposure_step: 0.05,
              render.auto_exposure_period_s: 3}
  - name: calibration
    sim: demo
    seeds: {first: 101, count: 5}
    sim_set: {errors.intrinsics_error: 0.0005, errors.principal_point_error_px: 0.5,
              errors.distortion_error: 0.003, errors.extrinsic_rotation_deg: 0.2,
              errors.extrinsic_translation_m: 0.015}
  - name: timing
    sim: demo
    seeds: {first: 101, count: 5}
    sim_set: {errors.lidar_time_offset_s: 0.0105, errors.timestamp_jitter_s: 0.0002,
              errors.frame_drop: 0.0002}
  # The groups above split: the one fault of each that costs the most, alone.
  - name: rolling-shutter
    sim: demo
    seeds: {first: 101, count: 5}
    sim_set: {render.rolling_shutter_s: 0.015}
  - name: photometric
    sim: demo
    seeds: {first: 101, count: 5}
    sim_set: {render.noise_sigma: 1.0, render.full_well: 32700, render.vignetting: 0.3,
              render.auto_exposure_step: 0.05, render.auto_exposure_period_s: 3}
  - name: extrinsic
    sim: demo
    seeds: {first: 101, count: 5}
    sim_set: {errors.extrinsic_rotation_deg: 0.2, errors.extrinsic_translation_m: 0.015}
  - name: lidar-clock
    sim: demo
    seeds: {first: 101, count: 5}
    sim_set: {errors.lidar_time_offset_s: 0.0105}
  # Added to the levels later (motion blur, mixed LiDAR returns at depth edges), each alone.
  - name: motion-blur
    sim: demo
    seeds: {first: 101, count: 5}
    sim_set: {render.exposure_time_s: 0.002}
  - name: mixed-returns
    sim: demo
    seeds: {first: 101, count: 5}
    sim_set: {lidar.mixed_returns: 0.25}
evaluations: [traj]
metrics:
  - traj.ate.translation_m.rmse
  - traj.kitti_drift.t_rel_percent
  - {key: traj.kitti_drift.r_rel_deg_per_100m, label: r_rel (deg/100 m)}
  - run.tracked_fraction
timeout: 1800
