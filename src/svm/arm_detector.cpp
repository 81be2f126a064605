#include "svm/arm_detector.h"

#include <chrono>
#include <stdexcept>

namespace sf {

namespace {
double msSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}
} // namespace

ArmDetector::ArmDetector(SvmModel model, int stride)
    : model_(std::make_unique<SvmModel>(std::move(model))), extractor_(model_->features),
      stride_(stride > 0 ? stride : model_->features.patch_size) {
  if (stride_ < 1 || stride_ > 4 * model_->features.patch_size)
    throw std::invalid_argument("stride must be 1..4x the patch size");
  classifier_ = std::make_unique<PatchClassifier>(*model_);
}

void ArmDetector::detect(const cv::Mat &image, const PixelLayout &layout, const CameraModel &camera,
                         const ArmGeometryConfig &cfg, ArmDetection &out) {
  out.grid = PatchGrid::centred(image.cols, image.rows, model_->features.patch_size, stride_);
  auto t0 = std::chrono::steady_clock::now();
  extractor_.computeGrid(image, layout, out.grid, feat_);
  out.ms_features = msSince(t0);
  t0 = std::chrono::steady_clock::now();
  classifier_->scores(feat_, out.scores);
  out.ms_classify = msSince(t0);
  t0 = std::chrono::steady_clock::now();
  // Ring-band evidence per patch: a fifth of the samples green (the ring markers' colour).
  ring_band_.resize(feat_.rows);
  for (int i = 0; i < feat_.rows; ++i)
    ring_band_[i] = feat_.at<float>(i, kGreenFractionFeature) >= 0.2f;
  geometry_.estimate(out.scores, out.grid, image, layout, camera, cfg, out.geometry, &ring_band_);
  out.ms_geometry = msSince(t0);
}

} // namespace sf
