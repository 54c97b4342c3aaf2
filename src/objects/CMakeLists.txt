dspslam_module(objects DEPS detect shape optim map)
