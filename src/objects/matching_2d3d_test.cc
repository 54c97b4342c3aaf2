#include "objects/matching_2d3d.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <map>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "camera/pinhole.h"
#include "objects/class_registry.h"

namespace dspslam::objects {
namespace {

using ::testing::ElementsAre;
using ::testing::IsEmpty;

constexpr int kWidth = 200, kHeight = 100;

// A mask of the image size filled on the inclusive pixel rectangle [x0, x1] × [y0, y1].
cv::Mat RectMask(int x0, int y0, int x1, int y1) {
  cv::Mat m = cv::Mat::zeros(kHeight, kWidth, CV_8UC1);
  cv::rectangle(m, cv::Point(x0, y0), cv::Point(x1, y1), cv::Scalar(255), cv::FILLED);
  return m;
}

// Every pixel of the inclusive rectangle, with a step: a 3D detection's projected points.
std::vector<cv::Point> Grid(int x0, int y0, int x1, int y1, int step = 1) {
  std::vector<cv::Point> pixels;
  for (int y = y0; y <= y1; y += step) {
    for (int x = x0; x <= x1; x += step) pixels.emplace_back(x, y);
  }
  return pixels;
}

// The default ratios: car / bus 0.5, motorcycle / pedestrian 0.3.
double DefaultRatio(std::string_view cls) { return ObjectsOptions::DefaultClass(cls)->point_ratio; }

std::map<int, int> Pairs(const MatchingResult& r) {
  std::map<int, int> pairs;
  for (const auto& m : r.matches) pairs[m.det3d] = m.det2d;
  return pairs;
}

TEST(Matching2D3D, ShareInsideCountsPixelsInTheMaskOrBox) {
  const MaskView mask{"car", RectMask(10, 10, 19, 19), {}};
  EXPECT_DOUBLE_EQ(ShareInside(Grid(10, 10, 29, 19), mask), 0.5);
  EXPECT_DOUBLE_EQ(ShareInside({}, mask), 0.0);
  // Pixels off the image count as outside, not as errors.
  EXPECT_DOUBLE_EQ(ShareInside({{-5, 12}, {12, 12}, {500, 12}, {12, 500}}, mask), 0.25);
  // An empty mask stands for its box (pixel edges: pixel centres 10 … 19 are inside).
  const MaskView box{"car", cv::Mat(), cv::Rect2d(9.5, 9.5, 10, 10)};
  EXPECT_DOUBLE_EQ(ShareInside(Grid(10, 10, 29, 19), box), 0.5);
  const MaskView bad{"car", cv::Mat::zeros(4, 4, CV_32F), {}};
  EXPECT_THROW(ShareInside({{1, 1}}, bad), std::invalid_argument);
}

TEST(Matching2D3D, ScoreMatrixIsMinusOneAcrossClasses) {
  const std::vector<ProjectedDetection3D> d3 = {{"car", Grid(10, 10, 19, 19)},
                                                {"pedestrian", Grid(10, 10, 19, 19)}};
  const std::vector<MaskView> d2 = {{"car", RectMask(10, 10, 19, 19), {}},
                                    {"bus", RectMask(0, 0, 199, 99), {}}};
  const Eigen::MatrixXd S = ScoreMatrix(d3, d2);
  EXPECT_EQ(S(0, 0), 1.0);
  EXPECT_EQ(S(0, 1), -1.0);
  EXPECT_EQ(S(1, 0), -1.0);
  EXPECT_EQ(S(1, 1), -1.0);
  const Eigen::MatrixXd A = ScoreMatrix(d3, d2, /*class_agnostic=*/true);
  EXPECT_EQ(A(1, 0), 1.0);
  EXPECT_EQ(A(1, 1), 1.0);
}

// Nested masks: a pedestrian stands in front of a bus and the bus's mask covers the
// pedestrian's pixels too. The pedestrian's mask is a little thinner than its points, so the
// pedestrian's box has more of its points in the bus mask (1.0) than in its own (0.71).
TEST(Matching2D3D, PedestrianInFrontOfBusNestedMasks) {
  std::vector<cv::Point> bus_points;
  for (const auto& p : Grid(20, 20, 179, 79, 4)) {
    if (p.x < 88 || p.x > 101) bus_points.push_back(p);  // occluded behind the pedestrian
  }
  const std::vector<ProjectedDetection3D> d3 = {{"pedestrian", Grid(88, 40, 101, 79)},
                                                {"bus", bus_points}};
  const std::vector<MaskView> d2 = {{"bus", RectMask(20, 20, 179, 79), {}},
                                    {"pedestrian", RectMask(90, 40, 99, 79), {}}};

  // Baseline: the pedestrian's box takes the bus mask, the pedestrian mask is left over.
  const MatchingResult base = PerBoxBestAssignment(d3, d2, DefaultRatio);
  EXPECT_EQ(Pairs(base), (std::map<int, int>{{0, 0}, {1, 0}}));
  EXPECT_THAT(base.unmatched_2d, ElementsAre(1));

  // Global greedy, class-consistent: each box gets its own mask.
  const MatchingResult r = GlobalGreedyAssignment(d3, d2, DefaultRatio);
  EXPECT_EQ(Pairs(r), (std::map<int, int>{{0, 1}, {1, 0}}));
  EXPECT_THAT(r.unmatched_3d, IsEmpty());
  EXPECT_THAT(r.unmatched_2d, IsEmpty());
  ASSERT_EQ(r.matches.size(), 2u);
  EXPECT_EQ(r.matches[0].det3d, 1);  // accepted in decreasing score: the bus (1.0) first
  EXPECT_NEAR(r.matches[1].score, 10.0 / 14.0, 1e-12);
}

// A car in front of a bus: the bus's mask bleeds over the car's upper half (the windows were
// segmented as bus) and the car's own mask only holds its lower 60 %.
TEST(Matching2D3D, CarPartlyInsideBusMask) {
  const std::vector<ProjectedDetection3D> d3 = {{"bus", Grid(80, 20, 179, 79, 3)},
                                                {"car", Grid(30, 50, 69, 89)}};
  const std::vector<MaskView> d2 = {{"car", RectMask(30, 66, 69, 89), {}},
                                    {"bus", RectMask(20, 20, 179, 79), {}}};
  const Eigen::MatrixXd A = ScoreMatrix(d3, d2, true);
  EXPECT_NEAR(A(1, 0), 0.6, 1e-12);
  EXPECT_NEAR(A(1, 1), 0.75, 1e-12);

  const MatchingResult base = PerBoxBestAssignment(d3, d2, DefaultRatio);
  EXPECT_EQ(Pairs(base), (std::map<int, int>{{0, 1}, {1, 1}}));  // both boxes on the bus mask
  EXPECT_THAT(base.unmatched_2d, ElementsAre(0));

  const MatchingResult r = GlobalGreedyAssignment(d3, d2, DefaultRatio);
  EXPECT_EQ(Pairs(r), (std::map<int, int>{{0, 1}, {1, 0}}));
}

// Same class, tangent masks: car B (behind) has a mask that spills over car A (in front). A has
// more points in B's mask (0.8) than in its own (0.7); one-to-one global greedy gives B its mask
// first (1.0) and A then takes its own.
TEST(Matching2D3D, OverlappingCarsOneToOne) {
  const std::vector<ProjectedDetection3D> d3 = {{"car", Grid(100, 40, 139, 79)},
                                                {"car", Grid(60, 30, 99, 69)}};
  const std::vector<MaskView> d2 = {{"car", RectMask(100, 52, 139, 79), {}},
                                    {"car", RectMask(60, 30, 139, 71), {}}};
  const MatchingResult base = PerBoxBestAssignment(d3, d2, DefaultRatio);
  EXPECT_EQ(Pairs(base), (std::map<int, int>{{0, 1}, {1, 1}}));

  const MatchingResult r = GlobalGreedyAssignment(d3, d2, DefaultRatio);
  EXPECT_EQ(Pairs(r), (std::map<int, int>{{0, 0}, {1, 1}}));
  ASSERT_EQ(r.matches.size(), 2u);
  EXPECT_EQ(r.matches[0].det3d, 1);
  EXPECT_DOUBLE_EQ(r.matches[0].score, 1.0);
  EXPECT_DOUBLE_EQ(r.matches[1].score, 0.7);
}

TEST(Matching2D3D, ClassConsistency) {
  // A motorcycle's points all fall in a car's mask, and there is no motorcycle mask: the
  // motorcycle stays a candidate without a mask; the car mask stays free.
  const std::vector<ProjectedDetection3D> d3 = {{"motorcycle", Grid(40, 40, 49, 59)}};
  const std::vector<MaskView> d2 = {{"car", RectMask(20, 20, 89, 79), {}}};
  const MatchingResult r = GlobalGreedyAssignment(d3, d2, DefaultRatio);
  EXPECT_THAT(r.matches, IsEmpty());
  EXPECT_THAT(r.unmatched_3d, ElementsAre(0));
  EXPECT_THAT(r.unmatched_2d, ElementsAre(0));
  EXPECT_EQ(PerBoxBestAssignment(d3, d2, DefaultRatio).matches.size(), 1u);  // baseline does
}

TEST(Matching2D3D, ClassPointRatioThresholds) {
  // 20 pixels each. Car: 9 inside (0.45 < 0.5), rejected although it is the global maximum;
  // that must not stop a pedestrian at 0.35 (≥ 0.3) from being accepted after it.
  const std::vector<ProjectedDetection3D> d3 = {{"car", Grid(0, 0, 19, 0)},
                                                {"pedestrian", Grid(0, 10, 19, 10)},
                                                {"car", Grid(0, 20, 19, 20)},
                                                {"car", Grid(0, 30, 19, 30)}};
  const std::vector<MaskView> d2 = {{"car", RectMask(0, 0, 8, 0), {}},
                                    {"pedestrian", RectMask(0, 10, 6, 10), {}},
                                    {"car", RectMask(0, 20, 9, 20), {}},   // exactly 0.5
                                    {"car", RectMask(0, 30, 0, 30), {}}};  // 0.05
  const MatchingResult r = GlobalGreedyAssignment(d3, d2, DefaultRatio);
  EXPECT_EQ(Pairs(r), (std::map<int, int>{{1, 1}, {2, 2}}));
  EXPECT_THAT(r.unmatched_3d, ElementsAre(0, 3));
  EXPECT_THAT(r.unmatched_2d, ElementsAre(0, 3));

  // A stricter pedestrian ratio rejects it.
  const MatchingResult strict = GlobalGreedyAssignment(
      d3, d2, [](std::string_view cls) { return cls == "pedestrian" ? 0.4 : 0.5; });
  EXPECT_EQ(Pairs(strict), (std::map<int, int>{{2, 2}}));
}

TEST(Matching2D3D, NoPointsOrNoDetections) {
  const std::vector<MaskView> d2 = {{"car", RectMask(0, 0, 199, 99), {}}};
  const MatchingResult r = GlobalGreedyAssignment({{"car", {}}}, d2, DefaultRatio);
  EXPECT_THAT(r.matches, IsEmpty());  // score 0 is not > 0
  EXPECT_THAT(r.unmatched_3d, ElementsAre(0));
  EXPECT_THAT(GlobalGreedyAssignment({}, d2, DefaultRatio).unmatched_2d, ElementsAre(0));
  EXPECT_THAT(GlobalGreedyAssignment({{"car", Grid(0, 0, 3, 3)}}, {}, DefaultRatio).unmatched_3d,
              ElementsAre(0));
}

TEST(Matching2D3D, TiesGoToTheSmallerIndices) {
  const std::vector<ProjectedDetection3D> d3 = {{"car", Grid(0, 0, 9, 9)},
                                                {"car", Grid(0, 0, 9, 9)}};
  const std::vector<MaskView> d2 = {{"car", RectMask(0, 0, 9, 9), {}},
                                    {"car", RectMask(0, 0, 9, 9), {}}};
  const MatchingResult r = GlobalGreedyAssignment(d3, d2, DefaultRatio);
  ASSERT_EQ(r.matches.size(), 2u);
  EXPECT_EQ(r.matches[0].det3d, 0);
  EXPECT_EQ(r.matches[0].det2d, 0);
  EXPECT_EQ(r.matches[1].det3d, 1);
  EXPECT_EQ(r.matches[1].det2d, 1);
}

TEST(Matching2D3D, RegistryPicksModeAndRatios) {
  const std::vector<ProjectedDetection3D> d3 = {{"pedestrian", Grid(88, 40, 101, 79)},
                                                {"truck", Grid(0, 0, 9, 9)}};
  const std::vector<MaskView> d2 = {{"bus", RectMask(20, 20, 179, 79), {}},
                                    {"pedestrian", RectMask(90, 40, 99, 79), {}},
                                    {"truck", RectMask(0, 0, 9, 9), {}}};
  ObjectsOptions o;
  const MatchingResult r = MatchDetections(d3, d2, ClassRegistry(o));
  EXPECT_EQ(Pairs(r), (std::map<int, int>{{0, 1}}));  // an unknown class is never matched
  o.matching = MatchingMode::kPerBoxBest;
  EXPECT_EQ(Pairs(MatchDetections(d3, d2, ClassRegistry(o))), (std::map<int, int>{{0, 0}}));
}

TEST(Matching2D3D, ProjectToPixelsRoundsAndDropsUnseenPoints) {
  const camera::Pinhole cam = camera::Pinhole::Ideal(100, 100, 99.5, 49.5, kWidth, kHeight);
  const std::vector<geometry::Vec3> points = {
      {0, 0, 10},              // principal point (99.5, 49.5) → rounds to (100, 50)
      {0.101, 0, 1},           // u = 109.6 → 110
      {0, 0, -5},              // behind
      {5, 0, 1},               // u = 599.5, off the image
      {-0.0049, -0.0049, 1}};  // (99.01, 49.01) → (99, 49)
  const auto px = ProjectToPixels(points, cam);
  EXPECT_THAT(px, ElementsAre(cv::Point(100, 50), cv::Point(110, 50), cv::Point(99, 49)));
}

TEST(Matching2D3D, MaskViewsOfDetections) {
  detect::Detection2D d;
  d.cls = "bus";
  d.mask = RectMask(1, 1, 2, 2);
  d.box = cv::Rect2d(0.5, 0.5, 2, 2);
  const auto views = ToMaskViews({d});
  ASSERT_EQ(views.size(), 1u);
  EXPECT_EQ(views[0].cls, "bus");
  EXPECT_EQ(views[0].mask.data, d.mask.data);  // a view, not a copy
  EXPECT_EQ(views[0].box, d.box);
}

}  // namespace
}  // namespace dspslam::objects
