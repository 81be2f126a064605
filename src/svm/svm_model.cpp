#include "svm/svm_model.h"

#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace sf {

namespace {

[[noreturn]] void fail(const std::string &path, const std::string &msg) {
  throw std::runtime_error(path + ": " + msg);
}

const char *kernelName(int k) {
  switch (k) {
  case cv::ml::SVM::LINEAR:
    return "linear";
  case cv::ml::SVM::POLY:
    return "poly";
  case cv::ml::SVM::RBF:
    return "rbf";
  case cv::ml::SVM::SIGMOID:
    return "sigmoid";
  case cv::ml::SVM::CHI2:
    return "chi2";
  case cv::ml::SVM::INTER:
    return "inter";
  default:
    return "custom";
  }
}

} // namespace

void SvmModel::standardise(cv::Mat &rows) const {
  CV_Assert(rows.type() == CV_32F && rows.cols == kPatchFeatureCount &&
            (int)feature_mean.size() == kPatchFeatureCount);
  for (int r = 0; r < rows.rows; ++r) {
    float *p = rows.ptr<float>(r);
    for (int k = 0; k < kPatchFeatureCount; ++k)
      p[k] = (p[k] - feature_mean[k]) * feature_inv_scale[k];
  }
}

std::string SvmModel::describe() const {
  std::ostringstream s;
  if (!svm)
    return "no SVM";
  s << kernelName(svm->getKernelType()) << " kernel";
  if (svm->getKernelType() == cv::ml::SVM::POLY)
    s << " degree " << svm->getDegree() << ", gamma " << svm->getGamma() << ", coef0 "
      << svm->getCoef0();
  else if (svm->getKernelType() != cv::ml::SVM::LINEAR)
    s << ", gamma " << svm->getGamma();
  s << ", C " << svm->getC() << ", " << svm->getSupportVectors().rows << " support vectors, "
    << kPatchFeatureCount << " features, " << features.patch_size << " px patches, sample step "
    << features.sample_step;
  return s.str();
}

void saveSvmModel(const SvmModel &model, const std::string &path) {
  if (!model.svm || !model.svm->isTrained())
    fail(path, "cannot save an untrained model");
  cv::FileStorage fs(path, cv::FileStorage::WRITE | cv::FileStorage::FORMAT_YAML);
  if (!fs.isOpened())
    fail(path, "cannot open the model file for writing");
  fs << "opencv_ml_svm"
     << "{";
  model.svm->write(fs);
  fs << "}";
  fs << "sf_svm_model"
     << "{";
  fs << "format"
     << "gst-stiffflop svmdetect model";
  fs << "format_version" << kSvmModelFormatVersion;
  fs << "feature_version" << model.feature_version;
  fs << "n_features" << kPatchFeatureCount;
  fs << "feature_names" << patchFeatureNames();
  fs << "patch_size" << model.features.patch_size;
  fs << "sample_step" << model.features.sample_step;
  fs << "arm_label" << kArmLabel << "background_label" << kBackgroundLabel;
  fs << "feature_mean" << model.feature_mean;
  fs << "feature_inv_scale" << model.feature_inv_scale;
  fs << "provenance" << model.provenance;
  fs << "}";
  fs.release();
}

SvmModel loadSvmModel(const std::string &path) {
  {
    std::ifstream probe(path, std::ios::binary);
    if (!probe)
      fail(path, "cannot open the model file");
  }
  SvmModel m;
  cv::FileStorage fs;
  try {
    fs.open(path, cv::FileStorage::READ);
  } catch (const cv::Exception &e) {
    fail(path, "not a readable model file (truncated or corrupt YAML?): " + e.err);
  }
  if (!fs.isOpened())
    fail(path, "not a readable model file");
  const cv::FileNode meta = fs["sf_svm_model"];
  if (meta.empty() || !meta.isMap())
    fail(path, "not an svmdetect model (no 'sf_svm_model' section; the file may be truncated)");
  const int fmt = meta["format_version"].empty() ? -1 : (int)meta["format_version"];
  if (fmt != kSvmModelFormatVersion)
    fail(path, "model format version " + std::to_string(fmt) + ", this build reads version " +
                   std::to_string(kSvmModelFormatVersion));
  m.feature_version = meta["feature_version"].empty() ? -1 : (int)meta["feature_version"];
  if (m.feature_version != kPatchFeatureVersion)
    fail(path, "trained with patch feature version " + std::to_string(m.feature_version) +
                   ", this build computes version " + std::to_string(kPatchFeatureVersion) +
                   " (retrain the model with this build's sf-svm-train)");
  const int nf = meta["n_features"].empty() ? -1 : (int)meta["n_features"];
  if (nf != kPatchFeatureCount)
    fail(path, "model has " + std::to_string(nf) + " features, expected " +
                   std::to_string(kPatchFeatureCount));
  m.features.patch_size = meta["patch_size"].empty() ? -1 : (int)meta["patch_size"];
  m.features.sample_step = meta["sample_step"].empty() ? -1 : (int)meta["sample_step"];
  try {
    m.features.validate();
  } catch (const std::exception &e) {
    fail(path, std::string("invalid feature configuration: ") + e.what());
  }
  meta["feature_mean"] >> m.feature_mean;
  meta["feature_inv_scale"] >> m.feature_inv_scale;
  if ((int)m.feature_mean.size() != kPatchFeatureCount ||
      (int)m.feature_inv_scale.size() != kPatchFeatureCount)
    fail(path,
         "feature standardisation must have " + std::to_string(kPatchFeatureCount) + " values");
  for (int k = 0; k < kPatchFeatureCount; ++k)
    if (!std::isfinite(m.feature_mean[k]) || !std::isfinite(m.feature_inv_scale[k]))
      fail(path, "feature standardisation holds a non-finite value");
  if (!meta["provenance"].empty())
    meta["provenance"] >> m.provenance;

  const cv::FileNode svmNode = fs["opencv_ml_svm"];
  if (svmNode.empty())
    fail(path, "no 'opencv_ml_svm' section (the file may be truncated)");
  try {
    m.svm = cv::ml::SVM::create();
    m.svm->read(svmNode);
  } catch (const cv::Exception &e) {
    fail(path, "the OpenCV SVM section is not readable: " + e.err);
  }
  if (!m.svm->isTrained() || m.svm->getSupportVectors().empty())
    fail(path, "the OpenCV SVM section holds no trained model");
  if (m.svm->getVarCount() != kPatchFeatureCount)
    fail(path, "the SVM expects " + std::to_string(m.svm->getVarCount()) + " features, expected " +
                   std::to_string(kPatchFeatureCount));
  const int type = m.svm->getType();
  if (type != cv::ml::SVM::C_SVC && type != cv::ml::SVM::NU_SVC)
    fail(path, "the SVM is not a classifier (C_SVC or NU_SVC)");
  cv::Mat alpha, svidx;
  try {
    m.svm->getDecisionFunction(0, alpha, svidx);
  } catch (const cv::Exception &) {
    fail(path, "the SVM has no decision function");
  }
  try {
    (void)m.svm->getDecisionFunction(1, alpha, svidx);
    fail(path, "the SVM has more than two classes (arm and background expected)");
  } catch (const cv::Exception &) {
    // expected: exactly one decision function for two classes
  }
  return m;
}

std::string defaultSvmModelPath() {
  // Installed location first, then the source tree (uninstalled builds and tests).
  const std::string candidates[] = {
      std::string(SF_SVM_DATADIR) + "/default-model.yml",
      std::string(SF_SVM_SOURCE_DATADIR) + "/default-model.yml",
  };
  for (const auto &c : candidates) {
    std::ifstream f(c);
    if (f)
      return c;
  }
  return {};
}

} // namespace sf
