dspslam_module(features DEPS camera)
