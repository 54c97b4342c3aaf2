#include "objects/point_grid.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace dspslam::objects {

PointGrid::PointGrid(const std::vector<geometry::Vec3>& points, double cell_m) : cell_(cell_m) {
  if (!(cell_m > 0)) throw std::invalid_argument("PointGrid: cell_m must be > 0");
  if (points.empty()) return;
  double max_x = points[0].x(), max_y = points[0].y();
  min_x_ = max_x;
  min_y_ = max_y;
  for (const geometry::Vec3& p : points) {
    min_x_ = std::min(min_x_, p.x());
    min_y_ = std::min(min_y_, p.y());
    max_x = std::max(max_x, p.x());
    max_y = std::max(max_y, p.y());
  }
  // A far stray return would make the dense array huge; cells grow instead (at most 1024 a
  // side, 4 MB), which costs only more candidates per query.
  cell_ = std::max(cell_, std::max(max_x - min_x_, max_y - min_y_) / 1023.0);
  nx_ = static_cast<int>(std::floor((max_x - min_x_) / cell_)) + 1;
  ny_ = static_cast<int>(std::floor((max_y - min_y_) / cell_)) + 1;
  // Counting sort by cell: the indices of one cell stay ascending.
  std::vector<int> cell_of(points.size());
  cell_start_.assign(static_cast<size_t>(nx_) * ny_ + 1, 0);
  for (size_t i = 0; i < points.size(); ++i) {
    cell_of[i] = CellY(points[i].y()) * nx_ + CellX(points[i].x());
    ++cell_start_[cell_of[i] + 1];
  }
  for (size_t c = 1; c < cell_start_.size(); ++c) cell_start_[c] += cell_start_[c - 1];
  index_.resize(points.size());
  std::vector<int> fill(cell_start_.begin(), cell_start_.end() - 1);
  for (size_t i = 0; i < points.size(); ++i) index_[fill[cell_of[i]]++] = static_cast<int>(i);
}

// Clamped in floating point before the cast: a query far outside the cloud (or a NaN) must
// not overflow the int.
static int ClampedCell(double offset, double cell, int n) {
  const double c = std::floor(offset / cell);
  if (c >= n - 1) return n - 1;
  return c >= 0 ? static_cast<int>(c) : 0;
}

int PointGrid::CellX(double x) const { return ClampedCell(x - min_x_, cell_, nx_); }

int PointGrid::CellY(double y) const { return ClampedCell(y - min_y_, cell_, ny_); }

std::vector<int> PointGrid::Near(double x, double y, double radius) const {
  std::vector<int> out;
  if (index_.empty() || x + radius < min_x_ || y + radius < min_y_ ||
      x - radius > min_x_ + nx_ * cell_ || y - radius > min_y_ + ny_ * cell_) {
    return out;
  }
  const int x0 = CellX(x - radius), x1 = CellX(x + radius);
  const int y0 = CellY(y - radius), y1 = CellY(y + radius);
  for (int cy = y0; cy <= y1; ++cy) {
    for (int c = cy * nx_ + x0; c <= cy * nx_ + x1; ++c) {
      out.insert(out.end(), index_.begin() + cell_start_[c], index_.begin() + cell_start_[c + 1]);
    }
  }
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace dspslam::objects
