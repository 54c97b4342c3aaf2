#pragma once
// Instance segmentation with an ONNX export of a YOLO segmentation network (Ultralytics
// YOLOv8-seg / YOLO11-seg, docs/detection_format.md §4) run by OpenCV DNN on the CPU: the 2D
// detector of the object front end (DESIGN §2) when no detection files are given.
//
// Per image: letterbox into the square input (aspect kept, grey 114 padding), forward, per
// candidate the best class, score threshold, class-wise NMS; each kept instance's mask is
// sigmoid(coefficients · prototypes), upsampled to the input, the padding removed, resized to
// the image, cropped to the box and thresholded.
#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>
#include <opencv2/dnn/dnn.hpp>

#include "detect/detection.h"

namespace dspslam::detect {

/// The 80 COCO class names in the order YOLO models trained on COCO use, with our names where
/// the object front end has a class: person → "pedestrian"; the others are COCO's own ("car",
/// "bus", "truck", "motorcycle", "bicycle", "traffic light", ...).
std::vector<std::string> CocoClassNames();

struct InstanceSegmenterOptions {
  std::filesystem::path model;    ///< the .onnx file
  int input_size = 640;           ///< square network input, pixels (the export's imgsz)
  double score_threshold = 0.25;  ///< candidates with a lower best class score are dropped
  double nms_iou = 0.45;          ///< boxes of one class overlapping more than this: keep the best
  double mask_threshold = 0.5;    ///< mask probability above which a pixel is on the instance
  int max_detections = 100;       ///< at most this many instances per image, best first
  /// The model's class index → our class name ("" drops the class); must have one name per
  /// class the model outputs.
  std::vector<std::string> class_names = CocoClassNames();
  /// Class names (after the mapping) to keep; empty keeps every class.
  std::vector<std::string> keep_classes = {"car",        "bus",     "truck",
                                           "motorcycle", "bicycle", "pedestrian"};

  /// Throws std::invalid_argument naming the first bad field.
  void Check() const;
};

class InstanceSegmenter {
 public:
  /// Checks the options and loads the network; throws core::InputError naming the file when it
  /// is missing or OpenCV cannot read it.
  explicit InstanceSegmenter(InstanceSegmenterOptions options);

  /// Instances in an 8-bit grey, BGR or BGRA image, best score first: box in image pixels
  /// (Detection2D's convention, clipped to the image) and a full-image CV_8U mask (255 on the
  /// instance). Throws core::InputError when the model's outputs do not have the YOLO-seg layout
  /// or its class count differs from class_names. Not const and not thread-safe: OpenCV's
  /// Net::forward keeps state; use one segmenter per thread.
  std::vector<Detection2D> Detect(const cv::Mat& image);

  const InstanceSegmenterOptions& options() const { return options_; }

 private:
  InstanceSegmenterOptions options_;
  cv::dnn::Net net_;
  std::vector<std::string> output_names_;
};

}  // namespace dspslam::detect
