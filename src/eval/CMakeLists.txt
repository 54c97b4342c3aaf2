dspslam_module(eval DEPS io shape LIBS nlohmann_json::nlohmann_json)
