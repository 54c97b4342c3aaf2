dspslam_module(map DEPS features geometry)
