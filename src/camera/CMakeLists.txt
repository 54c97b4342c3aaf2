dspslam_module(camera DEPS geometry LIBS opencv_core opencv_imgproc)
