dspslam_module(sim DEPS camera shape io lidar LIBS embree opencv_imgproc opencv_imgcodecs)
