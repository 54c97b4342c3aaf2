dspslam_module(shape DEPS geometry LIBS Eigen3::Eigen)
