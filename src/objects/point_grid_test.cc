#include "objects/point_grid.h"

#include <gtest/gtest.h>

#include <random>
#include <vector>

namespace dspslam::objects {
namespace {

using geometry::Vec3;

// What the grid must return: every point within the disc (it may return more), ascending.
void ExpectCoversDisc(const std::vector<Vec3>& points, const PointGrid& grid, double x, double y,
                      double r) {
  const std::vector<int> near = grid.Near(x, y, r);
  EXPECT_TRUE(std::is_sorted(near.begin(), near.end()));
  EXPECT_EQ(std::adjacent_find(near.begin(), near.end()), near.end()) << "an index twice";
  for (size_t i = 0; i < points.size(); ++i) {
    const double dx = points[i].x() - x, dy = points[i].y() - y;
    if (dx * dx + dy * dy <= r * r) {
      EXPECT_TRUE(std::binary_search(near.begin(), near.end(), static_cast<int>(i)))
          << "point " << i << " at (" << points[i].x() << ", " << points[i].y() << ") is within "
          << r << " m of (" << x << ", " << y << ") but not returned";
    }
  }
}

TEST(PointGrid, ReturnsEveryPointOfTheDiscAndFewOthers) {
  std::mt19937 rng(3);
  std::normal_distribution<double> near_sensor(0.0, 15.0);
  std::uniform_real_distribution<double> z(-2.0, 1.0);
  std::vector<Vec3> points(20000);
  for (Vec3& p : points) p = Vec3(near_sensor(rng), near_sensor(rng), z(rng));
  const PointGrid grid(points, 1.0);
  std::uniform_real_distribution<double> centre(-40.0, 40.0), radius(0.3, 4.0);
  size_t returned = 0, inside = 0;
  for (int q = 0; q < 200; ++q) {
    const double x = centre(rng), y = centre(rng), r = radius(rng);
    ExpectCoversDisc(points, grid, x, y, r);
    returned += grid.Near(x, y, r).size();
    for (const Vec3& p : points) inside += (p.head<2>() - geometry::Vec2(x, y)).norm() <= r;
  }
  // The cells under a disc hold at most (2r + 2 cells)² / (π r²) times its points: the grid
  // must be a filter, not a copy of the cloud.
  EXPECT_LT(returned, 8 * inside);
}

TEST(PointGrid, DiscsAtTheEdgeOrOutsideTheCloud) {
  const std::vector<Vec3> points = {{0, 0, 0}, {10, 5, 0}, {-3, 7, 1}, {10, 5, 2}};
  const PointGrid grid(points, 0.5);
  ExpectCoversDisc(points, grid, 10.2, 5.1, 0.5);  // on the last cell
  EXPECT_EQ(grid.Near(10, 5, 0.3), (std::vector<int>{1, 3}));
  EXPECT_TRUE(grid.Near(50, 50, 2).empty());
  EXPECT_TRUE(grid.Near(-10, 0, 2).empty());
  ExpectCoversDisc(points, grid, 0, 0, 100);  // one query over the whole cloud
  EXPECT_EQ(grid.Near(0, 0, 100).size(), points.size());
  EXPECT_EQ(grid.Near(0, 0, 1e300).size(), points.size());  // no int overflow in the cells
  EXPECT_TRUE(PointGrid({}, 1.0).Near(0, 0, 5).empty());
}

TEST(PointGrid, AStrayFarReturnKeepsTheArraySmallAndTheAnswersRight) {
  std::vector<Vec3> points = {{0, 0, 0}, {1, 1, 0}, {1e6, -1e6, 0}};
  const PointGrid grid(points, 0.1);
  ExpectCoversDisc(points, grid, 0.5, 0.5, 1.0);
  ExpectCoversDisc(points, grid, 1e6, -1e6, 1.0);
}

TEST(PointGrid, RejectsACellThatIsNotPositive) {
  EXPECT_THROW(PointGrid({}, 0.0), std::invalid_argument);
}

}  // namespace
}  // namespace dspslam::objects
