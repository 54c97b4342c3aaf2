dspslam_module(system DEPS tracking mapping loop LIBS Threads::Threads)
