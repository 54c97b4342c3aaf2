// The YOLO-seg segmenter on a tiny ONNX model written by tools/make_test_yoloseg.py: its outputs
// encode a known scene (the table below, the same as the script's) for a 1242 × 375 image, so
// the letterbox (scale 0.515, 223 px padding top) is exercised. Checked: count, classes, scores,
// boxes, masks, the score threshold, class-wise NMS, the class filter, grey input and the errors.
#include "detect/instance_segmenter.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <memory>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "testing/test_support.h"

namespace dspslam::detect {
namespace {

constexpr int kWidth = 1242, kHeight = 375;

/// One instance of the script's scene; edges in the Ultralytics convention (pixel i covers
/// [i, i + 1)), so the detector's box (pixel centres at integers) is these minus 0.5.
struct Truth {
  std::string cls;
  double score;
  cv::Rect2d box;  ///< x1, y1, width, height
  bool ellipse;    ///< mask: the ellipse inscribed in the box, else the box itself
};

Truth Car() { return {"car", 0.90, {100, 150, 320, 190}, false}; }
Truth Pedestrian() { return {"pedestrian", 0.80, {600, 60, 160, 300}, true}; }
Truth Bus() { return {"bus", 0.60, {880, 90, 300, 240}, true}; }
Truth Truck() { return {"truck", 0.50, {900, 100, 342, 240}, false}; }  // clipped at x = 1242
Truth TrafficLight() { return {"traffic light", 0.70, {1000, 10, 30, 70}, false}; }

cv::Mat ExpectedMask(const Truth& t) {
  cv::Mat m(kHeight, kWidth, CV_8U, cv::Scalar(0));
  const double cx = t.box.x + t.box.width / 2, cy = t.box.y + t.box.height / 2;
  for (int r = 0; r < kHeight; ++r) {
    for (int c = 0; c < kWidth; ++c) {
      const double x = c + 0.5, y = r + 0.5;  // pixel centre, Ultralytics convention
      const bool in_box =
          x >= t.box.x && x < t.box.x + t.box.width && y >= t.box.y && y < t.box.y + t.box.height;
      const double u = (x - cx) / (t.box.width / 2), v = (y - cy) / (t.box.height / 2);
      if (in_box && (!t.ellipse || u * u + v * v <= 1)) m.at<uchar>(r, c) = 255;
    }
  }
  return m;
}

double MaskIoU(const cv::Mat& a, const cv::Mat& b) {
  const int inter = cv::countNonZero(a & b), uni = cv::countNonZero(a | b);
  return uni > 0 ? static_cast<double>(inter) / uni : 0.0;
}

void ExpectMatches(const Detection2D& d, const Truth& t, double min_mask_iou = 0.9) {
  SCOPED_TRACE(t.cls);
  EXPECT_EQ(d.cls, t.cls);
  EXPECT_NEAR(d.score, t.score, 1e-5);
  const double x2 = std::min(t.box.x + t.box.width, static_cast<double>(kWidth));
  EXPECT_NEAR(d.box.x, t.box.x - 0.5, 1.5);
  EXPECT_NEAR(d.box.y, t.box.y - 0.5, 1.5);
  EXPECT_NEAR(d.box.x + d.box.width, x2 - 0.5, 1.5);
  EXPECT_NEAR(d.box.y + d.box.height, t.box.y + t.box.height - 0.5, 1.5);
  ASSERT_EQ(d.mask.type(), CV_8U);
  ASSERT_EQ(d.mask.size(), cv::Size(kWidth, kHeight));
  EXPECT_EQ(cv::countNonZero((d.mask != 0) & (d.mask != 255)), 0) << "mask values other than 0/255";
  EXPECT_GE(MaskIoU(d.mask, ExpectedMask(t)), min_mask_iou);
}

class InstanceSegmenterTest : public ::testing::Test {
 protected:
  // The model is written once for all tests (about a second of Python).
  static void SetUpTestSuite() {
    if (std::system("/usr/bin/python3 -c 'import onnx, numpy' > /dev/null 2>&1") != 0) return;
    dir_ = std::make_unique<testing::TempDir>();
    const std::string script = (testing::SourceDir() / "tools" / "make_test_yoloseg.py").string();
    const std::string cmd = "/usr/bin/python3 '" + script + "' '" + Model().string() + "'";
    script_ok_ = std::system(cmd.c_str()) == 0;
  }
  static void TearDownTestSuite() { dir_.reset(); }

  void SetUp() override {
    if (!dir_) {
      GTEST_SKIP() << "/usr/bin/python3 with onnx and numpy not available (Debian: apt-get "
                      "install python3-onnx); skipping the ONNX segmenter tests";
    }
    ASSERT_TRUE(script_ok_) << "tools/make_test_yoloseg.py failed";
  }

  static std::filesystem::path Model() { return dir_->path() / "test_yoloseg.onnx"; }

  static std::vector<Detection2D> Run(InstanceSegmenterOptions o, const cv::Mat& image) {
    o.model = Model();
    InstanceSegmenter segmenter(std::move(o));
    return segmenter.Detect(image);
  }

  static cv::Mat Image() { return cv::Mat(kHeight, kWidth, CV_8UC3, cv::Scalar(40, 80, 120)); }

  static inline std::unique_ptr<testing::TempDir> dir_;
  static inline bool script_ok_ = false;
};

TEST_F(InstanceSegmenterTest, FindsTheSceneWithDefaults) {
  const std::vector<Detection2D> dets = Run({}, Image());
  // The low-score bicycle is below 0.25, the car's duplicate loses the NMS, the traffic light is
  // not a movable class; the bus and the truck overlap but are of different classes.
  ASSERT_EQ(dets.size(), 4u);
  ExpectMatches(dets[0], Car());
  ExpectMatches(dets[1], Pedestrian());
  ExpectMatches(dets[2], Bus());
  ExpectMatches(dets[3], Truck());
}

TEST_F(InstanceSegmenterTest, MaskIsCroppedToTheBox) {
  // The car's prototype reaches 60 px right of and 30 px above its box.
  const std::vector<Detection2D> dets = Run({}, Image());
  ASSERT_FALSE(dets.empty());
  const cv::Mat& m = dets[0].mask;
  EXPECT_EQ(cv::countNonZero(m(cv::Rect(421, 120, 60, 220))), 0);
  EXPECT_EQ(cv::countNonZero(m(cv::Rect(100, 120, 320, 29))), 0);
  EXPECT_GT(cv::countNonZero(m(cv::Rect(100, 150, 320, 190))), 0.95 * 320 * 190);
}

TEST_F(InstanceSegmenterTest, GreyImageGivesTheSameDetections) {
  cv::Mat grey;
  cv::cvtColor(Image(), grey, cv::COLOR_BGR2GRAY);
  const std::vector<Detection2D> a = Run({}, Image()), b = Run({}, grey);
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].cls, b[i].cls);
    EXPECT_EQ(a[i].box, b[i].box);
    EXPECT_EQ(cv::countNonZero(a[i].mask != b[i].mask), 0);
  }
}

TEST_F(InstanceSegmenterTest, ScoreThresholdAndNms) {
  InstanceSegmenterOptions o;
  o.score_threshold = 0.05;  // the bicycle (0.10) now passes
  std::vector<Detection2D> dets = Run(o, Image());
  ASSERT_EQ(dets.size(), 5u);
  EXPECT_EQ(dets[4].cls, "bicycle");
  EXPECT_NEAR(dets[4].score, 0.10, 1e-5);

  o = {};
  o.nms_iou = 0.95;  // the duplicate overlaps the car with IoU 0.90: both stay
  dets = Run(o, Image());
  ASSERT_EQ(dets.size(), 5u);
  EXPECT_EQ(dets[0].cls, "car");
  EXPECT_EQ(dets[2].cls, "car");
  EXPECT_NEAR(dets[2].score, 0.70, 1e-5);
}

TEST_F(InstanceSegmenterTest, ClassFilterAndNames) {
  InstanceSegmenterOptions o;
  o.keep_classes.clear();  // every class
  std::vector<Detection2D> dets = Run(o, Image());
  ASSERT_EQ(dets.size(), 5u);
  ExpectMatches(dets[2], TrafficLight(), 0.7);  // 4 × 9 prototype cells: a coarse mask

  o.keep_classes = {"pedestrian"};
  dets = Run(o, Image());
  ASSERT_EQ(dets.size(), 1u);
  ExpectMatches(dets[0], Pedestrian());

  o = {};
  o.class_names[2] = "vehicle";  // the model's class 2 (COCO car) under another name
  o.keep_classes = {"vehicle"};
  dets = Run(o, Image());
  ASSERT_EQ(dets.size(), 1u);
  EXPECT_EQ(dets[0].cls, "vehicle");

  o = {};
  o.class_names = {"a", "b"};  // the model has 80 classes
  try {
    Run(o, Image());
    ADD_FAILURE() << "no error for a class count mismatch";
  } catch (const core::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("has 80 classes but 2 class names"), std::string::npos)
        << e.what();
  }
}

TEST(InstanceSegmenterErrors, MissingOrBadModelNamesTheFile) {
  testing::TempDir dir;
  InstanceSegmenterOptions o;
  o.model = dir / "nope.onnx";
  try {
    InstanceSegmenter s(o);
    ADD_FAILURE() << "no error for a missing model";
  } catch (const core::InputError& e) {
    EXPECT_NE(std::string(e.what()).find(o.model.string() + ": no such ONNX model file"),
              std::string::npos)
        << e.what();
  }
  o.model = dir / "garbage.onnx";
  std::ofstream(o.model) << "not an ONNX file";
  try {
    InstanceSegmenter s(o);
    ADD_FAILURE() << "no error for a file that is not ONNX";
  } catch (const core::InputError& e) {
    EXPECT_NE(std::string(e.what()).find(o.model.string() + ": OpenCV cannot load"),
              std::string::npos)
        << e.what();
  }
}

TEST(InstanceSegmenterErrors, OptionChecks) {
  auto bad = [](auto change) {
    InstanceSegmenterOptions o;
    o.model = "m.onnx";
    change(o);
    return o;
  };
  EXPECT_NO_THROW(bad([](InstanceSegmenterOptions&) {}).Check());
  EXPECT_THROW(bad([](auto& o) { o.model.clear(); }).Check(), std::invalid_argument);
  EXPECT_THROW(bad([](auto& o) { o.input_size = 600; }).Check(), std::invalid_argument);
  EXPECT_THROW(bad([](auto& o) { o.score_threshold = 0; }).Check(), std::invalid_argument);
  EXPECT_THROW(bad([](auto& o) { o.nms_iou = 1.5; }).Check(), std::invalid_argument);
  EXPECT_THROW(bad([](auto& o) { o.mask_threshold = 1; }).Check(), std::invalid_argument);
  EXPECT_THROW(bad([](auto& o) { o.class_names.clear(); }).Check(), std::invalid_argument);
  EXPECT_EQ(CocoClassNames().size(), 80u);
  EXPECT_EQ(CocoClassNames()[0], "pedestrian");
  EXPECT_EQ(CocoClassNames()[2], "car");
  EXPECT_EQ(CocoClassNames()[3], "motorcycle");
}

}  // namespace
}  // namespace dspslam::detect
