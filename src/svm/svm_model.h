// The svmdetect model file: OpenCV's SVM (cv::ml::SVM::write format, first top-level node
// "opencv_ml_svm", so cv::ml::SVM::load() reads it too) plus our feature configuration,
// feature standardisation and versions in a second node "sf_svm_model". One YAML file.
#pragma once

#include <string>
#include <vector>

#include <opencv2/ml.hpp>

#include "svm/patch_features.h"

namespace sf {

constexpr int kSvmModelFormatVersion = 1;
// Class labels used for training: the arm is +1, the background -1.
constexpr int kArmLabel = 1, kBackgroundLabel = -1;

struct SvmModel {
  PatchFeatureConfig features;
  int feature_version = kPatchFeatureVersion;
  std::vector<float> feature_mean; // standardisation: (x - mean) * inv_scale
  std::vector<float> feature_inv_scale;
  cv::Ptr<cv::ml::SVM> svm;
  std::string provenance; // how it was made (command line, data), free text

  // Standardises raw feature rows (CV_32F, kPatchFeatureCount columns) in place.
  void standardise(cv::Mat &rows) const;
  // Short description: kernel, parameters, number of support vectors.
  std::string describe() const;
};

// Writes @model to @path (YAML). Throws std::runtime_error on failure.
void saveSvmModel(const SvmModel &model, const std::string &path);

// Reads and validates a model. Throws std::runtime_error with a message naming the file and the
// problem (unreadable/truncated, not an svmdetect model, other format/feature version, wrong
// number of features, untrained or not a two-class C-SVC/nu-SVC).
SvmModel loadSvmModel(const std::string &path);

// Where the default model shipped with the sources/installation is (empty if none is found).
std::string defaultSvmModelPath();

} // namespace sf
