// Fast exact evaluation of a trained svmdetect model on many patches.
//
// A polynomial kernel (gamma s.x + coef0)^p of degree p <= 3 (and the linear kernel) is
// collapsed once into one polynomial of the features: f(x) = k0 + w1.x + x'W2x + W3[x,x,x],
// whose cost does not depend on the number of support vectors. It is evaluated in float for
// blocks of patches at a time (vectorised across patches). Patches whose collapsed value lies
// within a calibrated rounding margin of the decision boundary are re-evaluated with
// cv::ml::SVM::predict, so the decisions are exactly those of OpenCV. Other kernels (RBF, ...)
// are evaluated with cv::ml::SVM::predict (slow, but exact).
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "svm/svm_model.h"

namespace sf {

class PatchClassifier {
public:
  explicit PatchClassifier(const SvmModel &model);

  // Scores of raw (not yet standardised) feature rows: > 0 means arm. For a collapsed model
  // this is the SVM decision value (signed so that the arm is positive).
  void scores(const cv::Mat &raw_features, std::vector<float> &out);
  // The same through cv::ml::SVM::predict for every row (the reference, and the slow path).
  void scoresOpenCV(const cv::Mat &raw_features, std::vector<float> &out);

  bool collapsed() const { return collapsed_; }
  float margin() const { return margin_; }
  // Patches re-evaluated by OpenCV in the last scores() call (near the boundary).
  int lastFallbacks() const { return last_fallbacks_; }
  int coefficientCount() const { return int(coef_.size()); }

private:
  void collapse();
  void calibrateMargin();
  void evaluateBlock(const float *x, int stride, int n, float *out) const;

  const SvmModel &model_;
  bool collapsed_ = false;
  int degree_ = 0;
  int arm_sign_ = 1; // sign that turns OpenCV's decision value into "arm positive"
  float margin_ = 0;
  int last_fallbacks_ = 0;
  // Packed coefficients in the evaluation order (see evaluateBlock).
  float k0_ = 0;
  std::vector<float> coef_;
  cv::Mat std_, soa_; // scratch: standardised rows, features transposed into blocks
  cv::Mat one_row_, one_res_;
};

} // namespace sf
