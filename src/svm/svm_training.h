// Training of the svmdetect patch classifier with cv::ml::SVM: patch sampling from labelled
// images (image + arm mask), balanced classes, k-fold cross-validation over a hyper-parameter
// grid, and a report (CV accuracy, confusion matrix, precision/recall, chosen parameters).
#pragma once

#include <functional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "svm/svm_model.h"

namespace sf {

struct LabelledImage {
  std::string name;
  cv::Mat image; // 8-bit BGR
  cv::Mat mask;  // 8-bit, same size, > 127 where the arm is
};

// Reads image + mask PNG pairs from @dir: DIR/images/X.png (or DIR/frames/X.png, the layout of
// the synthetic dataset exporter) with DIR/masks/X.png, or DIR/X.png with DIR/X_mask.png. Throws
// std::runtime_error for an empty or missing folder, an image without mask, an unreadable file, or
// a mask whose size differs from its image.
std::vector<LabelledImage> loadImageMaskFolder(const std::string &dir);

// Mixed patches (partly arm): a patch is an arm sample when at least arm_min_fraction of its
// pixels are arm, a background sample when at most bg_max_fraction are, and is not used for
// training in between (its label would be a coin toss, and the geometry step refines the
// boundary anyway).
struct PatchSampling {
  double arm_min_fraction = 0.6;
  double bg_max_fraction = 0.4;
  int candidates_per_image = 400; // random patch positions drawn per image
  int max_per_class = 2500;       // after balancing: at most this many of each class
  unsigned seed = 1;
};

struct PatchSamples {
  cv::Mat features;        // raw features, CV_32F, one row per patch
  std::vector<int> labels; // kArmLabel / kBackgroundLabel
  int arm_candidates = 0, bg_candidates = 0, mixed_discarded = 0;
};

using ProgressFn = std::function<void(int done, int total, const std::string &what)>;

// Draws random patch positions in every image, labels them from the mask, and balances the
// classes (equal numbers of arm and background samples, randomly chosen).
PatchSamples samplePatches(const std::vector<LabelledImage> &images,
                           const PatchFeatureConfig &features, const PatchSampling &sampling,
                           const ProgressFn &progress = {});

// Hard-sample mining: after a first model is trained, every image is classified on a full patch
// grid (at a random offset), and the background patches it calls arm (or nearly: decision value
// above -margin) and the arm patches it misses (below +margin) are added to the samples before
// retraining. Rare but confusable background (instrument shafts, wet highlights) is a few per
// cent of the random candidates at most; mining puts it into the training set.
struct HardSampleMining {
  int rounds = 0;           // 0 = off
  int max_per_class = 1500; // hard samples added per round and class, at most
  double margin = 0.5;      // decision-value margin that still counts as hard
};

struct MiningReport {
  long hard_background = 0, hard_arm = 0; // found (before the cap) in the last round
  long added_background = 0, added_arm = 0;
};

// Classifies the full grid of every image with @model and appends hard samples to @samples.
MiningReport mineHardSamples(const std::vector<LabelledImage> &images, const SvmModel &model,
                             const PatchSampling &sampling, const HardSampleMining &mining,
                             PatchSamples &samples, const ProgressFn &progress = {});

struct SvmTrainingConfig {
  int kernel = 1; // cv::ml::SVM::KernelTypes (POLY)
  double degree = 3;
  double coef0 = 1;
  std::vector<double> c_grid = {0.1, 1, 10};
  std::vector<double> gamma_grid; // empty: {0.5, 1, 2} / n_features (not used by LINEAR)
  int folds = 5;
  int max_iterations = 20000;
  unsigned seed = 1;
};

struct ConfusionMatrix {
  long tp = 0, fn = 0, fp = 0, tn = 0; // arm = positive
  long total() const { return tp + fn + fp + tn; }
  double accuracy() const { return total() ? double(tp + tn) / total() : 0; }
  double precision() const { return tp + fp ? double(tp) / (tp + fp) : 0; }
  double recall() const { return tp + fn ? double(tp) / (tp + fn) : 0; }
};

struct GridResult {
  double c = 0, gamma = 0;
  ConfusionMatrix cv;
};

struct TrainingReport {
  std::vector<GridResult> grid;
  GridResult best;
  int samples = 0, support_vectors = 0;
  double seconds = 0;
  std::string text() const; // human-readable report
};

// Cross-validates every grid point (stratified folds), retrains the best on all samples and
// returns the model (with standardisation and feature configuration filled in).
SvmModel trainSvmModel(const PatchSamples &samples, const PatchFeatureConfig &features,
                       const SvmTrainingConfig &cfg, TrainingReport *report,
                       const ProgressFn &progress = {});

} // namespace sf
