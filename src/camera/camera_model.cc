#include "camera/camera_model.h"

#include "camera/kannala_brandt.h"
#include "camera/pinhole.h"

namespace dspslam::camera {

CameraModel::CameraModel(const CameraOptions& options) : options_(options) { options_.Check(); }

bool CameraModel::InImage(const Vec2& uv, double border) const {
  // Written so that NaN compares false and the point is rejected.
  return uv.x() >= border - 0.5 && uv.x() < options_.width - 0.5 - border &&
         uv.y() >= border - 0.5 && uv.y() < options_.height - 0.5 - border;
}

bool CameraModel::InView(const Vec3& p_cam) const {
  const auto uv = Project(p_cam);
  return uv && InImage(*uv);
}

std::unique_ptr<CameraModel> MakeCamera(const CameraOptions& options) {
  options.Check();
  switch (options.type) {
    case CameraType::kPinhole:
      return std::make_unique<Pinhole>(options);
    case CameraType::kKannalaBrandt8:
      return std::make_unique<KannalaBrandt8>(options);
  }
  throw std::logic_error("MakeCamera: unknown camera type");
}

}  // namespace dspslam::camera
