dspslam_module(geometry DEPS core LIBS Eigen3::Eigen)
