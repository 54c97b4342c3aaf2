#include "detect/instance_segmenter.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <stdexcept>
#include <utility>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"

namespace dspslam::detect {

std::vector<std::string> CocoClassNames() {
  return {"pedestrian",    "bicycle",      "car",
          "motorcycle",    "airplane",     "bus",
          "train",         "truck",        "boat",
          "traffic light", "fire hydrant", "stop sign",
          "parking meter", "bench",        "bird",
          "cat",           "dog",          "horse",
          "sheep",         "cow",          "elephant",
          "bear",          "zebra",        "giraffe",
          "backpack",      "umbrella",     "handbag",
          "tie",           "suitcase",     "frisbee",
          "skis",          "snowboard",    "sports ball",
          "kite",          "baseball bat", "baseball glove",
          "skateboard",    "surfboard",    "tennis racket",
          "bottle",        "wine glass",   "cup",
          "fork",          "knife",        "spoon",
          "bowl",          "banana",       "apple",
          "sandwich",      "orange",       "broccoli",
          "carrot",        "hot dog",      "pizza",
          "donut",         "cake",         "chair",
          "couch",         "potted plant", "bed",
          "dining table",  "toilet",       "tv",
          "laptop",        "mouse",        "remote",
          "keyboard",      "cell phone",   "microwave",
          "oven",          "toaster",      "sink",
          "refrigerator",  "book",         "clock",
          "vase",          "scissors",     "teddy bear",
          "hair drier",    "toothbrush"};
}

void InstanceSegmenterOptions::Check() const {
  auto require = [](bool ok, const std::string& what) {
    if (!ok) throw std::invalid_argument("InstanceSegmenterOptions: " + what);
  };
  require(!model.empty(), "model: no .onnx file given");
  // YOLO's largest stride is 32: other sizes do not tile into its feature maps.
  require(input_size >= 32 && input_size % 32 == 0,
          "input_size must be a positive multiple of 32, got " + std::to_string(input_size));
  require(score_threshold > 0 && score_threshold <= 1, "score_threshold must be in (0, 1]");
  require(nms_iou > 0 && nms_iou <= 1, "nms_iou must be in (0, 1]");
  require(mask_threshold > 0 && mask_threshold < 1, "mask_threshold must be in (0, 1)");
  require(max_detections >= 1, "max_detections must be >= 1");
  require(!class_names.empty(), "class_names must not be empty");
  for (const std::string& c : keep_classes) require(!c.empty(), "keep_classes: an empty name");
}

namespace {

/// How the image sits in the square input: resized by sx, sy to new_w × new_h (the aspect kept
/// up to rounding) and padded by pad_x, pad_y on the left and top; Ultralytics' letterbox, so the
/// network sees what it was trained on.
struct Letterbox {
  double sx = 1, sy = 1;
  int new_w = 0, new_h = 0, pad_x = 0, pad_y = 0;
};

Letterbox ComputeLetterbox(int width, int height, int size) {
  Letterbox lb;
  const double r = std::min(static_cast<double>(size) / width, static_cast<double>(size) / height);
  lb.new_w = std::clamp(static_cast<int>(std::lround(width * r)), 1, size);
  lb.new_h = std::clamp(static_cast<int>(std::lround(height * r)), 1, size);
  // The exact factors of the resize, not r: the content is stretched by these.
  lb.sx = static_cast<double>(lb.new_w) / width;
  lb.sy = static_cast<double>(lb.new_h) / height;
  lb.pad_x = (size - lb.new_w) / 2;
  lb.pad_y = (size - lb.new_h) / 2;
  return lb;
}

/// The letterboxed 3-channel BGR input image (grey and BGRA images converted: the network wants
/// three channels).
cv::Mat LetterboxImage(const cv::Mat& image, const Letterbox& lb, int size) {
  cv::Mat bgr = image;
  if (image.channels() == 1) cv::cvtColor(image, bgr, cv::COLOR_GRAY2BGR);
  if (image.channels() == 4) cv::cvtColor(image, bgr, cv::COLOR_BGRA2BGR);
  cv::Mat input(size, size, CV_8UC3, cv::Scalar(114, 114, 114));  // YOLO's padding grey
  cv::Mat content = input(cv::Rect(lb.pad_x, lb.pad_y, lb.new_w, lb.new_h));
  // Right size and type already: resize writes into the view instead of reallocating.
  cv::resize(bgr, content, content.size(), 0, 0, cv::INTER_LINEAR);
  return input;
}

/// A box from the network (input pixels, pixel i covering [i, i + 1)) in image pixels with
/// Detection2D's convention (pixel centres at integers), clipped to the image.
cv::Rect2d ToImageBox(const cv::Rect2d& b, const Letterbox& lb, int width, int height) {
  const double x1 = std::clamp((b.x - lb.pad_x) / lb.sx - 0.5, -0.5, width - 0.5);
  const double y1 = std::clamp((b.y - lb.pad_y) / lb.sy - 0.5, -0.5, height - 0.5);
  const double x2 = std::clamp((b.x + b.width - lb.pad_x) / lb.sx - 0.5, -0.5, width - 0.5);
  const double y2 = std::clamp((b.y + b.height - lb.pad_y) / lb.sy - 0.5, -0.5, height - 0.5);
  return {x1, y1, x2 - x1, y2 - y1};
}

/// The full-image mask of one instance from its prototype-resolution probabilities: upsampled to
/// the input, the padding cut off, resized to the image; on (255) where above the threshold and
/// the pixel centre lies in the box (the prototypes are shared by all instances, so the box keeps
/// one instance's mask from spilling onto its neighbours).
cv::Mat InstanceMask(const cv::Mat& prob, const Letterbox& lb, int size, const cv::Rect2d& box,
                     cv::Size image_size, double threshold) {
  cv::Mat input_prob, image_prob;
  cv::resize(prob, input_prob, cv::Size(size, size), 0, 0, cv::INTER_LINEAR);
  cv::resize(input_prob(cv::Rect(lb.pad_x, lb.pad_y, lb.new_w, lb.new_h)), image_prob, image_size,
             0, 0, cv::INTER_LINEAR);
  cv::Mat mask(image_size, CV_8U, cv::Scalar(0));
  const int c0 = std::max(0, static_cast<int>(std::ceil(box.x)));
  const int r0 = std::max(0, static_cast<int>(std::ceil(box.y)));
  const int c1 = std::min(image_size.width, static_cast<int>(std::ceil(box.x + box.width)));
  const int r1 = std::min(image_size.height, static_cast<int>(std::ceil(box.y + box.height)));
  if (c1 <= c0 || r1 <= r0) return mask;
  const cv::Rect roi(c0, r0, c1 - c0, r1 - r0);
  cv::Mat on = mask(roi);
  cv::compare(image_prob(roi), threshold, on, cv::CMP_GT);
  return mask;
}

struct Candidate {
  int column = 0;  ///< candidate index in output0
  int cls = 0;     ///< model class index
  float score = 0;
  cv::Rect2d box;  ///< input pixels
};

}  // namespace

InstanceSegmenter::InstanceSegmenter(InstanceSegmenterOptions options)
    : options_(std::move(options)) {
  options_.Check();
  const std::string file = options_.model.string();
  if (!std::filesystem::is_regular_file(options_.model)) {
    core::ThrowInputError(file, "no such ONNX model file");
  }
  try {
    net_ = cv::dnn::readNetFromONNX(file);
  } catch (const cv::Exception& e) {
    core::ThrowInputError(
        file, "OpenCV cannot load this ONNX model (export with opset <= 12?): " + e.msg);
  }
  if (net_.empty()) core::ThrowInputError(file, "OpenCV loaded an empty network");
  net_.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
  net_.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
  output_names_ = net_.getUnconnectedOutLayersNames();
  if (output_names_.size() != 2) {
    core::ThrowInputError(file,
                          "expected the 2 outputs of a YOLO-seg export (detections and "
                          "mask prototypes), found " +
                              std::to_string(output_names_.size()));
  }
  spdlog::info("{}: YOLO-seg model, input {}x{}, {} class names", file, options_.input_size,
               options_.input_size, options_.class_names.size());
}

std::vector<Detection2D> InstanceSegmenter::Detect(const cv::Mat& image) {
  if (image.empty() || image.depth() != CV_8U ||
      (image.channels() != 1 && image.channels() != 3 && image.channels() != 4)) {
    throw std::invalid_argument("InstanceSegmenter::Detect: need an 8-bit 1, 3 or 4 channel image");
  }
  const std::string file = options_.model.string();
  const int size = options_.input_size;
  const Letterbox lb = ComputeLetterbox(image.cols, image.rows, size);
  // RGB in [0, 1], NCHW: what Ultralytics feeds its models.
  const cv::Mat blob = cv::dnn::blobFromImage(LetterboxImage(image, lb, size), 1.0 / 255.0,
                                              cv::Size(), cv::Scalar(), /*swapRB=*/true);
  std::vector<cv::Mat> outputs;
  try {
    net_.setInput(blob);
    net_.forward(outputs, output_names_);
  } catch (const cv::Exception& e) {
    core::ThrowInputError(file, "forward pass failed at input size " + std::to_string(size) +
                                    " (does the export's imgsz match?): " + e.msg);
  }
  // The two outputs by shape (names differ between exporters): [1, 4 + nc + nm, N] detections
  // and [1, nm, mh, mw] prototypes.
  cv::Mat det, protos;
  for (const cv::Mat& m : outputs) (m.dims == 3 ? det : protos) = m;
  if (det.empty() || protos.dims != 4 || det.size[0] != 1 || protos.size[0] != 1) {
    core::ThrowInputError(file, "outputs are not [1, 4 + classes + 32, N] and [1, 32, mh, mw]");
  }
  const int nm = protos.size[1], mh = protos.size[2], mw = protos.size[3];
  const int rows = det.size[1], n = det.size[2];
  const int nc = rows - 4 - nm;
  if (nc != static_cast<int>(options_.class_names.size())) {
    core::ThrowInputError(file + ": output0", "has " + std::to_string(nc) + " classes but " +
                                                  std::to_string(options_.class_names.size()) +
                                                  " class names are given");
  }
  const cv::Mat table(rows, n, CV_32F, det.ptr<float>());

  // Best class per candidate, row by row (the rows are contiguous in memory).
  std::vector<float> best(n, -1.0f);
  std::vector<int> best_cls(n, 0);
  for (int c = 0; c < nc; ++c) {
    const float* s = table.ptr<float>(4 + c);
    for (int j = 0; j < n; ++j) {
      if (s[j] > best[j]) {
        best[j] = s[j];
        best_cls[j] = c;
      }
    }
  }
  auto kept_class = [&](int c) {
    const std::string& name = options_.class_names[c];
    const auto& keep = options_.keep_classes;
    return !name.empty() &&
           (keep.empty() || std::find(keep.begin(), keep.end(), name) != keep.end());
  };
  std::map<int, std::vector<Candidate>> by_class;
  for (int j = 0; j < n; ++j) {
    if (best[j] < options_.score_threshold || !kept_class(best_cls[j])) continue;
    const float cx = table.at<float>(0, j), cy = table.at<float>(1, j);
    const float w = table.at<float>(2, j), h = table.at<float>(3, j);
    by_class[best_cls[j]].push_back({j, best_cls[j], best[j], {cx - w / 2, cy - h / 2, w, h}});
  }
  // NMS per class: a car and a pedestrian may overlap, two boxes of one car may not.
  std::vector<Candidate> kept;
  for (const auto& [cls, cands] : by_class) {
    std::vector<cv::Rect2d> boxes;
    std::vector<float> scores;
    for (const Candidate& c : cands) {
      boxes.push_back(c.box);
      scores.push_back(c.score);
    }
    std::vector<int> keep;
    cv::dnn::NMSBoxes(boxes, scores, static_cast<float>(options_.score_threshold),
                      static_cast<float>(options_.nms_iou), keep);
    for (int i : keep) kept.push_back(cands[i]);
  }
  std::stable_sort(kept.begin(), kept.end(),
                   [](const Candidate& a, const Candidate& b) { return a.score > b.score; });
  if (static_cast<int>(kept.size()) > options_.max_detections) kept.resize(options_.max_detections);
  if (kept.empty()) return {};

  // Mask probabilities of all kept instances at once: sigmoid([k × nm] · [nm × mh·mw]).
  cv::Mat coeffs(static_cast<int>(kept.size()), nm, CV_32F);
  for (int i = 0; i < coeffs.rows; ++i) {
    for (int k = 0; k < nm; ++k)
      coeffs.at<float>(i, k) = table.at<float>(4 + nc + k, kept[i].column);
  }
  cv::Mat logits = coeffs * cv::Mat(nm, mh * mw, CV_32F, protos.ptr<float>()), prob;
  cv::exp(-logits, prob);
  prob = 1.0 / (1.0 + prob);

  std::vector<Detection2D> out;
  for (int i = 0; i < coeffs.rows; ++i) {
    Detection2D d;
    d.cls = options_.class_names[kept[i].cls];
    d.score = kept[i].score;
    d.box = ToImageBox(kept[i].box, lb, image.cols, image.rows);
    if (d.box.width <= 0 || d.box.height <= 0) continue;  // entirely in the padding
    d.mask = InstanceMask(prob.row(i).reshape(1, mh), lb, size, d.box, image.size(),
                          options_.mask_threshold);
    out.push_back(std::move(d));
  }
  return out;
}

}  // namespace dspslam::detect
