// The whole svmdetect analysis of one frame: patch grid -> features -> collapsed SVM scores ->
// arm geometry. Holds its scratch buffers; one instance per stream.
#pragma once

#include <memory>

#include "svm/arm_geometry.h"
#include "svm/patch_classifier.h"
#include "svm/patch_features.h"
#include "svm/svm_model.h"

namespace sf {

struct ArmDetection {
  PatchGrid grid;
  std::vector<float> scores; // grid order, > 0 = arm
  ArmGeometry geometry;
  double ms_features = 0, ms_classify = 0, ms_geometry = 0; // thread CPU time
};

class ArmDetector {
public:
  // @stride 0: the model's patch size (non-overlapping patches).
  ArmDetector(SvmModel model, int stride);
  const SvmModel &model() const { return *model_; }
  PatchClassifier &classifier() { return *classifier_; }
  PatchFeatureExtractor &features() { return extractor_; }
  int stride() const { return stride_; }

  // Frames smaller than one patch give an empty grid and no arm (not an error).
  void detect(const cv::Mat &image, const PixelLayout &layout, const CameraModel &camera,
              const ArmGeometryConfig &cfg, ArmDetection &out);

private:
  std::unique_ptr<SvmModel> model_; // stable address: the classifier refers to it
  std::unique_ptr<PatchClassifier> classifier_;
  PatchFeatureExtractor extractor_;
  ArmGeometryEstimator geometry_;
  int stride_;
  cv::Mat feat_;
  std::vector<unsigned char> ring_band_;
};

} // namespace sf
