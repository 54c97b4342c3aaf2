add_subdirectory(dspslam)
