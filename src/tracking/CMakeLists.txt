dspslam_module(tracking DEPS map optim lidar)
