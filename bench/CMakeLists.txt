# Google Benchmark programs; each prints its figures (see bench/README.md for how to run them).

# Camera: KB8 projection, fisheye mask rectification (contour vs remap); see README.md.
add_executable(bench_camera bench_camera.cc)
target_link_libraries(bench_camera PRIVATE dspslam_camera benchmark::benchmark)

# Shape decoder: evaluation throughput, gradients, shipped vs DeepSDF 8x512; see README.md.
add_executable(bench_decoder bench_decoder.cc)
target_link_libraries(bench_decoder PRIVATE dspslam_shape benchmark::benchmark)

# Shape: object reconstruction (pose + shape optimisation) and decoder mesh extraction for the
# shipped and the 8x512 DeepSDF architectures; see README.md.
add_executable(bench_shape bench_shape.cc)
target_link_libraries(bench_shape PRIVATE dspslam_shape benchmark::benchmark)
target_compile_definitions(bench_shape PRIVATE DSPSLAM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# Simulator: generation speed, ORB features per frame, doc snapshots (a plain program: one run of a
# preset is the measurement); see README.md.
add_executable(bench_sim bench_sim.cc)
target_link_libraries(bench_sim PRIVATE dspslam_sim opencv_features2d)

# LiDAR depth association: rectify keypoints vs distort points, coverage; see README.md.
add_executable(bench_lidar bench_lidar.cc)
target_link_libraries(bench_lidar PRIVATE dspslam_lidar dspslam_io opencv_features2d opencv_imgproc)

# Keypoints, LiDAR-depth share and the share of depth keypoints on vehicles, real against
# simulated (a plain program); see README.md.
add_executable(bench_depth_share bench_depth_share.cc)
target_link_libraries(bench_depth_share PRIVATE dspslam_detect dspslam_lidar dspslam_io
  opencv_features2d opencv_imgproc opencv_imgcodecs nlohmann_json::nlohmann_json)

# Features: ORB extraction (Extract vs cv::ORB::detectAndCompute) and spatial spread (a plain
# program); see README.md.
add_executable(bench_features bench_features.cc)
target_link_libraries(bench_features PRIVATE dspslam_features opencv_imgcodecs)

# Optim: pose-only optimisation and local bundle adjustment; see README.md.
add_executable(bench_optim bench_optim.cc)
target_link_libraries(bench_optim PRIVATE dspslam_optim benchmark::benchmark)

# Backbone: tracking time per frame, realtime drops at 10/25 Hz, depth strategies in the
# pipeline (a plain program over simulator sequences); see README.md.
add_executable(bench_tracking bench_tracking.cc)
target_link_libraries(bench_tracking PRIVATE dspslam_runner dspslam_sim dspslam_eval)

# Object reconstruction: synchronous vs asynchronous pool (Alg. 2), latency at 25 Hz arrival (a
# plain program); see README.md.
add_executable(bench_reconstruction bench_reconstruction.cc)
target_link_libraries(bench_reconstruction PRIVATE dspslam_objects)
target_compile_definitions(bench_reconstruction PRIVATE DSPSLAM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# Doc pictures: the objects of a run drawn into one of its frames (docs/objects.md).
add_executable(render_objects render_objects.cc)
target_link_libraries(render_objects PRIVATE dspslam_io dspslam_shape opencv_imgcodecs nlohmann_json::nlohmann_json)

# Classical LiDAR detector on KITTI scans: boxes drawn into image_02 and a bird's-eye view.
add_executable(render_detections render_detections.cc)
target_link_libraries(render_detections PRIVATE dspslam_detect dspslam_io opencv_imgcodecs opencv_imgproc)

# Objects: the paper's efficiency table, SR vs AR, cars vs multi-class (a plain program).
add_executable(bench_objects bench_objects.cc)
target_link_libraries(bench_objects PRIVATE dspslam_runner)
target_compile_definitions(bench_objects PRIVATE DSPSLAM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# The KITTI clip's ego motion from the LiDAR alone, on all points and on the static structure
# only (a plain program; issue 17); see README.md.
add_executable(kitti_static_odometry kitti_static_odometry.cc)
target_link_libraries(kitti_static_odometry PRIVATE dspslam_eval dspslam_detect dspslam_io
  dspslam_camera opencv_imgproc)
