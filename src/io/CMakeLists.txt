dspslam_module(io DEPS camera lidar features LIBS opencv_core opencv_imgcodecs nlohmann_json::nlohmann_json)
