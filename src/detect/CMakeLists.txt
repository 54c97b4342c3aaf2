dspslam_module(detect DEPS lidar LIBS opencv_core opencv_imgproc opencv_dnn TEST_LIBS dspslam_io)
