dspslam_module(eval DEPS io LIBS nlohmann_json::nlohmann_json)
