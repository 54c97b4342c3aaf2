# Google Benchmark programs; each prints its figures (see bench/README.md for how to run them).

# Camera: KB8 projection, fisheye mask rectification (contour vs remap); see README_camera.md.
add_executable(bench_camera bench_camera.cc)
target_link_libraries(bench_camera PRIVATE dspslam_camera benchmark::benchmark)
