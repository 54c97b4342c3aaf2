dspslam_module(io DEPS camera lidar features map detect objects LIBS opencv_core opencv_imgproc opencv_imgcodecs nlohmann_json::nlohmann_json zstd)
