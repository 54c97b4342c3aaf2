dspslam_module(loop DEPS map optim)
