dspslam_module(system DEPS tracking mapping LIBS Threads::Threads)
