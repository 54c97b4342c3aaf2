#pragma once
// The small interface the shape optimiser (shape_optimizer.h) is written against: a signed
// distance field in the normalised object frame, conditioned on a shape code, with analytic
// gradients with respect to the point and the code. Two implementations:
//   - DecoderShapeModel: an adapter over a learned SdfDecoder (sdf_decoder.h);
//   - EggShapeModel: an analytic, front/back-asymmetric ellipsoid whose code is the offsets of
//     its radii, so the optimiser can be tested without trained weights.
//
// Frames and units (sdf_decoder.h): points are in the normalised object frame (x forward,
// y left, z up, origin at the box centre, one unit = the object's scale s in metres, s ≈ half
// the box diagonal); SDF values are in the same normalised units, negative inside.
//
// Thread-safety: implementations may keep scratch memory (DecoderShapeModel keeps the decoder
// workspace), so use one model object per thread; they are cheap to construct.
#include <Eigen/Core>

#include "shape/sdf_decoder.h"

namespace dspslam::shape {

class ShapeModel {
 public:
  virtual ~ShapeModel() = default;

  /// Length of the shape code z.
  virtual int code_size() const = 0;
  /// SDF at every column of `points`; *sdf is resized to points.cols().
  virtual void Evaluate(const Eigen::Matrix3Xf& points, const Eigen::VectorXf& code,
                        Eigen::VectorXf* sdf) const = 0;
  /// Same plus gradients: grad_point (3×N) = d sdf_i / d x_i, grad_code (code_size × N) =
  /// d sdf_i / d z. Either gradient pointer may be null.
  virtual void EvaluateWithGradients(const Eigen::Matrix3Xf& points, const Eigen::VectorXf& code,
                                     Eigen::VectorXf* sdf, Eigen::Matrix3Xf* grad_point,
                                     Eigen::MatrixXf* grad_code) const = 0;
};

/// ShapeModel over a learned decoder. Holds a reference to the decoder (which must outlive the
/// adapter) and its own workspace: one adapter per thread. Header-only so that code not using
/// decoders does not link the decoder implementation.
class DecoderShapeModel final : public ShapeModel {
 public:
  explicit DecoderShapeModel(const SdfDecoder& decoder) : decoder_(decoder) {}

  int code_size() const override { return decoder_.code_size(); }
  void Evaluate(const Eigen::Matrix3Xf& points, const Eigen::VectorXf& code,
                Eigen::VectorXf* sdf) const override {
    decoder_.Evaluate(points, code, sdf, &workspace_);
  }
  void EvaluateWithGradients(const Eigen::Matrix3Xf& points, const Eigen::VectorXf& code,
                             Eigen::VectorXf* sdf, Eigen::Matrix3Xf* grad_point,
                             Eigen::MatrixXf* grad_code) const override {
    decoder_.EvaluateWithGradients(points, code, sdf, grad_point, grad_code, &workspace_);
  }
  const SdfDecoder& decoder() const { return decoder_; }

 private:
  const SdfDecoder& decoder_;
  mutable DecoderWorkspace workspace_;
};

/// Analytic stand-in: an "egg", an axis-aligned ellipsoid whose forward half (x > x0) has
/// radius r_front and rear half radius r_back along x, radii r_y and r_z across, centred so
/// that its tight box is centred at the origin (x0 = (r_back − r_front) / 2). Code (4 values):
/// offsets added to the base radii (r_front, r_back, r_y, r_z). The SDF is the ellipsoid bound
/// k0 (k0 − 1) / k1 of sdf_primitives.h (exact zero level, unit gradient on the surface), C¹
/// across the two halves. Stateless, thread-safe.
class EggShapeModel final : public ShapeModel {
 public:
  static constexpr int kCodeSize = 4;
  /// Base radii (normalised units). The default has the proportions of a small car with a
  /// half box diagonal of about 1.
  explicit EggShapeModel(const Eigen::Vector4d& base_radii = Eigen::Vector4d(0.95, 0.65, 0.4, 0.3));

  int code_size() const override { return kCodeSize; }
  void Evaluate(const Eigen::Matrix3Xf& points, const Eigen::VectorXf& code,
                Eigen::VectorXf* sdf) const override;
  void EvaluateWithGradients(const Eigen::Matrix3Xf& points, const Eigen::VectorXf& code,
                             Eigen::VectorXf* sdf, Eigen::Matrix3Xf* grad_point,
                             Eigen::MatrixXf* grad_code) const override;

  /// Double-precision SDF of one point (the same function), with optional gradients.
  double Sdf(const Eigen::Vector3d& p, const Eigen::Vector4d& code,
             Eigen::Vector3d* grad_point = nullptr, Eigen::Vector4d* grad_code = nullptr) const;
  /// (length, width, height) of the tight box for a code, normalised units.
  Eigen::Vector3d BoxDimensions(const Eigen::Vector4d& code) const;
  const Eigen::Vector4d& base_radii() const { return base_; }

 private:
  Eigen::Vector4d base_;
};

}  // namespace dspslam::shape
