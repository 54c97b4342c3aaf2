dspslam_module(lidar DEPS camera)
