dspslam_module(optim DEPS camera map LIBS Ceres::ceres)
