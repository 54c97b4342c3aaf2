#include "eval/detection_metrics.h"

#include <numbers>

#include <gtest/gtest.h>

namespace dspslam::eval {
namespace {

using detect::Detection3D;
using geometry::Vec3;

Detection3D Car(double x, double y, double yaw = 0, double score = 1) {
  return {"car", score, Vec3(x, y, -0.8), Vec3(4, 2, 1.5), yaw, 0};
}

// Two frames, four cars: one detection exact, one a false positive, one shifted by 1 m along
// its length (IoU 6 / 10 = 0.6), one turned front to back (the same box). Hand-computed below.
std::vector<FrameBoxes> Frames() {
  return {{{Car(10, 0), Car(20, 5)}, {Car(10, 0, 0, 0.9), Car(40, -8, 0, 0.8)}},
          {{Car(15, 3), Car(30, -3)}, {Car(16, 3, 0, 0.7), Car(30, -3, std::numbers::pi, 0.6)}}};
}

TEST(EvaluateDetections, PrecisionRecallAndR40ByHand) {
  const DetectionReport r = EvaluateDetections(Frames());
  ASSERT_EQ(r.classes.size(), 1u);
  const ClassDetectionReport& c = r.classes[0];
  EXPECT_EQ(c.ground_truth, 4);
  EXPECT_EQ(c.detections, 4);
  ASSERT_EQ(c.scores.size(), 4u);  // BEV 0.5, 0.7, 3D 0.5, 0.7
  // IoU 0.5: three true positives. Ranked T F T T: precision 1, .5, .67, .75 at recall .25, .25,
  // .5, .75; the envelope is 1 up to recall .25 and .75 up to .75: (10 × 1 + 20 × .75) / 40.
  for (int k : {0, 2}) {
    EXPECT_EQ(c.scores[k].tp, 3);
    EXPECT_EQ(c.scores[k].fp, 1);
    EXPECT_EQ(c.scores[k].fn, 1);
    EXPECT_DOUBLE_EQ(c.scores[k].precision, 0.75);
    EXPECT_DOUBLE_EQ(c.scores[k].recall, 0.75);
    EXPECT_NEAR(c.scores[k].ap, 25.0 / 40, 1e-12);
  }
  // IoU 0.7: the shifted one fails. Ranked T F F T: envelope 1 up to .25, .5 up to .5.
  for (int k : {1, 3}) {
    EXPECT_EQ(c.scores[k].tp, 2);
    EXPECT_NEAR(c.scores[k].ap, 15.0 / 40, 1e-12);
  }
  EXPECT_EQ(c.scores[0].iou_kind, "bev");
  EXPECT_EQ(c.scores[2].iou_kind, "3d");
  // Headings of the three pairs: 0°, 0°, 180° (flipped); modulo 180° all 0.
  EXPECT_EQ(c.yaw_pairs, 3);
  EXPECT_NEAR(c.yaw_error_median_deg, 0.0, 1e-9);
  EXPECT_NEAR(c.axis_error_median_deg, 0.0, 1e-9);
  EXPECT_NEAR(c.flipped_share, 1.0 / 3, 1e-12);
}

TEST(EvaluateDetections, ClassesAreScoredApartAndHeightCountsIn3D) {
  std::vector<FrameBoxes> frames = Frames();
  Detection3D ped{"pedestrian", 0.9, Vec3(5, 1, -0.9), Vec3(0.6, 0.6, 1.7), 0, 0};
  frames[0].first.push_back(ped);
  ped.cls = "car";  // the right place, the wrong class: a car false positive, a missed pedestrian
  frames[0].second.push_back(ped);
  Detection3D lifted = frames[1].first[1];
  lifted.centre.z() += 0.75;  // half its height higher: BEV IoU 1, 3D IoU 6 / (24 − 6)
  frames[1].second[1] = lifted;
  const DetectionReport r = EvaluateDetections(frames);
  ASSERT_EQ(r.classes.size(), 2u);
  EXPECT_EQ(r.classes[0].cls, "car");
  EXPECT_EQ(r.classes[0].detections, 5);
  EXPECT_EQ(r.classes[0].scores[1].tp, 2);  // BEV 0.7: exact and lifted
  EXPECT_EQ(r.classes[0].scores[3].tp, 1);  // 3D 0.7: the lifted one fails
  EXPECT_EQ(r.classes[1].cls, "pedestrian");
  EXPECT_EQ(r.classes[1].ground_truth, 1);
  EXPECT_EQ(r.classes[1].scores[0].tp, 0);
  EXPECT_EQ(r.classes[1].scores[0].ap, 0.0);
}

TEST(EvaluateDetections, NothingDetectedScoresZeroAndNothingToFindIsNoError) {
  const DetectionReport r = EvaluateDetections({{{Car(10, 0)}, {}}, {{}, {}}});
  ASSERT_EQ(r.classes.size(), 1u);
  EXPECT_EQ(r.classes[0].scores[0].recall, 0.0);
  EXPECT_EQ(r.classes[0].scores[0].ap, 0.0);
  EXPECT_EQ(r.frames, 2);
  EXPECT_TRUE(EvaluateDetections({}).classes.empty());
}

}  // namespace
}  // namespace dspslam::eval
