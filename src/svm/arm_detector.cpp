#include "svm/arm_detector.h"

#include <ctime>
#include <stdexcept>

namespace sf {

namespace {
// Thread CPU time: what this stream's thread spent, not what other processes took from the core
// (the figures are per core, and the machines they are measured on are shared).
double threadMs() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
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
  double t0 = threadMs();
  extractor_.computeGrid(image, layout, out.grid, feat_);
  out.ms_features = threadMs() - t0;
  t0 = threadMs();
  classifier_->scores(feat_, out.scores);
  out.ms_classify = threadMs() - t0;
  t0 = threadMs();
  // Ring-band evidence per patch: a fifth of the samples green (the ring markers' colour).
  ring_band_.resize(feat_.rows);
  for (int i = 0; i < feat_.rows; ++i)
    ring_band_[i] = feat_.at<float>(i, kGreenFractionFeature) >= 0.2f;
  geometry_.estimate(out.scores, out.grid, image, layout, camera, cfg, out.geometry, &ring_band_,
                     &feat_);
  out.ms_geometry = threadMs() - t0;
}

} // namespace sf
