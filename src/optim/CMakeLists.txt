dspslam_module(optim DEPS camera LIBS Ceres::ceres)
