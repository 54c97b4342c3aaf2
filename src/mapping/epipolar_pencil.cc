#include "mapping/epipolar_pencil.h"

namespace dspslam::mapping {

EpipolarPencil::EpipolarPencil(const geometry::Vec3& baseline, const std::vector<int>& ids,
                               const std::vector<geometry::Vec3>& rays,
                               const std::vector<double>& tolerance)
    : axis_(baseline.normalized()) {
  e1_ = axis_.unitOrthogonal();
  e2_ = axis_.cross(e1_);
  for (int j : ids) {
    const double x = rays[j].dot(e1_), y = rays[j].dot(e2_);
    const double sin_delta = tolerance[j] / std::hypot(x, y);  // inf on the axis
    auto band = std::find_if(bands_.begin(), bands_.end(),
                             [&](const Band& b) { return sin_delta < std::sin(b.half_width); });
    if (band != bands_.end()) {
      band->sorted.emplace_back(Angle(x, y), j);
    } else {
      near_epipole_.push_back(j);
    }
  }
  for (Band& b : bands_) std::sort(b.sorted.begin(), b.sorted.end());
}

double EpipolarPencil::Angle(double x, double y) {
  const double a = std::atan2(y, x);
  return a < 0 ? a + M_PI : (a >= M_PI ? a - M_PI : a);
}

}  // namespace dspslam::mapping
