dspslam_module(core LIBS spdlog::spdlog Threads::Threads)
