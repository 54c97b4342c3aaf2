dspslam_module(mapping DEPS map optim objects)
