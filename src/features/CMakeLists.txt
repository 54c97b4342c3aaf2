dspslam_module(features DEPS camera LIBS opencv_core opencv_imgproc opencv_features2d
               TEST_LIBS opencv_imgcodecs)
