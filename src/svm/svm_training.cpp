#include "svm/svm_training.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <numeric>
#include <random>
#include <sstream>
#include <stdexcept>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "svm/patch_classifier.h"

namespace sf {

namespace fsys = std::filesystem;

namespace {

bool isPng(const fsys::path &p) {
  std::string e = p.extension().string();
  std::transform(e.begin(), e.end(), e.begin(), ::tolower);
  return e == ".png";
}

LabelledImage readPair(const fsys::path &img, const fsys::path &mask) {
  LabelledImage li;
  li.name = img.filename().string();
  li.image = cv::imread(img.string(), cv::IMREAD_COLOR);
  if (li.image.empty())
    throw std::runtime_error(img.string() + ": not a readable image");
  li.mask = cv::imread(mask.string(), cv::IMREAD_GRAYSCALE);
  if (li.mask.empty())
    throw std::runtime_error(mask.string() + ": not a readable mask");
  if (li.mask.size() != li.image.size())
    throw std::runtime_error(mask.string() + ": mask is " + std::to_string(li.mask.cols) + "x" +
                             std::to_string(li.mask.rows) + " but its image is " +
                             std::to_string(li.image.cols) + "x" + std::to_string(li.image.rows));
  return li;
}

} // namespace

std::vector<LabelledImage> loadImageMaskFolder(const std::string &dir) {
  const fsys::path root(dir);
  std::error_code ec;
  if (!fsys::is_directory(root, ec))
    throw std::runtime_error(dir + ": not a folder");
  std::vector<std::pair<fsys::path, fsys::path>> pairs;
  // images/ + masks/, or frames/ + masks/ (what the synthetic dataset exporter writes).
  const fsys::path imgdir =
      fsys::is_directory(root / "images", ec) ? root / "images" : root / "frames";
  if (fsys::is_directory(imgdir, ec) && fsys::is_directory(root / "masks", ec)) {
    for (const auto &e : fsys::directory_iterator(imgdir))
      if (e.is_regular_file() && isPng(e.path())) {
        const fsys::path m = root / "masks" / e.path().filename();
        if (!fsys::exists(m))
          throw std::runtime_error(e.path().string() + ": no mask " + m.string());
        pairs.emplace_back(e.path(), m);
      }
  } else {
    for (const auto &e : fsys::directory_iterator(root)) {
      if (!e.is_regular_file() || !isPng(e.path()))
        continue;
      const std::string stem = e.path().stem().string();
      if (stem.size() > 5 && stem.compare(stem.size() - 5, 5, "_mask") == 0)
        continue;
      const fsys::path m = root / (stem + "_mask.png");
      if (!fsys::exists(m))
        throw std::runtime_error(e.path().string() + ": no mask " + m.string());
      pairs.emplace_back(e.path(), m);
    }
  }
  if (pairs.empty())
    throw std::runtime_error(dir + ": no image + mask pairs (expected images/X.png or "
                                   "frames/X.png with masks/X.png, or X.png with X_mask.png)");
  std::sort(pairs.begin(), pairs.end());
  std::vector<LabelledImage> out;
  for (const auto &p : pairs)
    out.push_back(readPair(p.first, p.second));
  return out;
}

PatchSamples samplePatches(const std::vector<LabelledImage> &images,
                           const PatchFeatureConfig &features, const PatchSampling &sampling,
                           const ProgressFn &progress) {
  features.validate();
  if (images.empty())
    throw std::runtime_error("no training images");
  const int P = features.patch_size;
  PatchFeatureExtractor fx(features);
  std::mt19937 rng(sampling.seed);
  cv::Mat armFeat, bgFeat, f;
  PatchSamples out;
  cv::Mat bin, integ;
  for (size_t i = 0; i < images.size(); ++i) {
    const LabelledImage &li = images[i];
    if (li.image.type() != CV_8UC3)
      throw std::runtime_error(li.name + ": training images must be 8-bit colour");
    if (li.mask.size() != li.image.size() || li.mask.type() != CV_8UC1)
      throw std::runtime_error(li.name + ": mask must be 8-bit grey of the image's size");
    if (li.image.cols < P || li.image.rows < P)
      throw std::runtime_error(li.name + ": image is smaller than one patch");
    cv::threshold(li.mask, bin, 127, 1, cv::THRESH_BINARY);
    cv::integral(bin, integ, CV_32S);
    std::uniform_int_distribution<int> ux(0, li.image.cols - P), uy(0, li.image.rows - P);
    std::vector<cv::Point> tl;
    std::vector<int> lab;
    for (int k = 0; k < sampling.candidates_per_image; ++k) {
      const int x = ux(rng), y = uy(rng);
      const int s = integ.at<int>(y + P, x + P) - integ.at<int>(y, x + P) -
                    integ.at<int>(y + P, x) + integ.at<int>(y, x);
      const double frac = double(s) / (P * P);
      if (frac >= sampling.arm_min_fraction) {
        tl.push_back({x, y});
        lab.push_back(kArmLabel);
      } else if (frac <= sampling.bg_max_fraction) {
        tl.push_back({x, y});
        lab.push_back(kBackgroundLabel);
      } else {
        ++out.mixed_discarded;
      }
    }
    fx.compute(li.image, PixelLayout::bgr(), tl, f);
    for (size_t k = 0; k < tl.size(); ++k) {
      if (lab[k] == kArmLabel)
        armFeat.push_back(f.row(int(k)));
      else
        bgFeat.push_back(f.row(int(k)));
    }
    if (progress)
      progress(int(i + 1), int(images.size()), "sampling patches");
  }
  out.arm_candidates = armFeat.rows;
  out.bg_candidates = bgFeat.rows;
  if (armFeat.rows == 0 || bgFeat.rows == 0)
    throw std::runtime_error(std::string("the masks give no ") +
                             (armFeat.rows == 0 ? "arm" : "background") +
                             " patches: training needs both classes");
  const int n = std::min({armFeat.rows, bgFeat.rows, sampling.max_per_class});
  auto pick = [&](const cv::Mat &m, int label) {
    std::vector<int> idx(m.rows);
    std::iota(idx.begin(), idx.end(), 0);
    std::shuffle(idx.begin(), idx.end(), rng);
    for (int k = 0; k < n; ++k) {
      out.features.push_back(m.row(idx[k]));
      out.labels.push_back(label);
    }
  };
  pick(armFeat, kArmLabel);
  pick(bgFeat, kBackgroundLabel);
  return out;
}

MiningReport mineHardSamples(const std::vector<LabelledImage> &images, const SvmModel &model,
                             const PatchSampling &sampling, const HardSampleMining &mining,
                             PatchSamples &samples, const ProgressFn &progress) {
  const int P = model.features.patch_size;
  PatchFeatureExtractor fx(model.features);
  PatchClassifier cls(model);
  std::mt19937 rng(sampling.seed + 7919u * unsigned(samples.features.rows));
  std::uniform_int_distribution<int> off(0, P - 1);
  cv::Mat hardBg, hardArm, f, bin, integ;
  std::vector<float> sc;
  std::vector<cv::Point> tl;
  for (size_t i = 0; i < images.size(); ++i) {
    const LabelledImage &li = images[i];
    cv::threshold(li.mask, bin, 127, 1, cv::THRESH_BINARY);
    cv::integral(bin, integ, CV_32S);
    // A full grid at a random offset, so mined positions differ from the detection grid's.
    const int ox = off(rng), oy = off(rng);
    tl.clear();
    for (int y = oy; y + P <= li.image.rows; y += P)
      for (int x = ox; x + P <= li.image.cols; x += P)
        tl.push_back({x, y});
    fx.compute(li.image, PixelLayout::bgr(), tl, f);
    cls.scores(f, sc);
    for (size_t k = 0; k < tl.size(); ++k) {
      const int x = tl[k].x, y = tl[k].y;
      const double frac = double(integ.at<int>(y + P, x + P) - integ.at<int>(y, x + P) -
                                 integ.at<int>(y + P, x) + integ.at<int>(y, x)) /
                          (P * P);
      if (frac <= sampling.bg_max_fraction && sc[k] > -mining.margin)
        hardBg.push_back(f.row(int(k)));
      else if (frac >= sampling.arm_min_fraction && sc[k] < mining.margin)
        hardArm.push_back(f.row(int(k)));
    }
    if (progress)
      progress(int(i + 1), int(images.size()), "mining hard samples");
  }
  MiningReport rep;
  rep.hard_background = hardBg.rows;
  rep.hard_arm = hardArm.rows;
  auto add = [&](const cv::Mat &m, int label) {
    std::vector<int> idx(m.rows);
    std::iota(idx.begin(), idx.end(), 0);
    std::shuffle(idx.begin(), idx.end(), rng);
    const int n = std::min(m.rows, mining.max_per_class);
    for (int k = 0; k < n; ++k) {
      samples.features.push_back(m.row(idx[k]));
      samples.labels.push_back(label);
    }
    return n;
  };
  rep.added_background = add(hardBg, kBackgroundLabel);
  rep.added_arm = add(hardArm, kArmLabel);
  return rep;
}

namespace {

cv::Ptr<cv::ml::SVM> makeSvm(const SvmTrainingConfig &cfg, double c, double gamma) {
  auto svm = cv::ml::SVM::create();
  svm->setType(cv::ml::SVM::C_SVC);
  svm->setKernel(cfg.kernel);
  svm->setC(c);
  if (cfg.kernel != cv::ml::SVM::LINEAR)
    svm->setGamma(gamma);
  if (cfg.kernel == cv::ml::SVM::POLY) {
    svm->setDegree(cfg.degree);
    svm->setCoef0(cfg.coef0);
  } else if (cfg.kernel == cv::ml::SVM::SIGMOID) {
    svm->setCoef0(cfg.coef0);
  }
  svm->setTermCriteria(cv::TermCriteria(cv::TermCriteria::MAX_ITER + cv::TermCriteria::EPS,
                                        cfg.max_iterations, 1e-3));
  return svm;
}

void train(cv::Ptr<cv::ml::SVM> &svm, const cv::Mat &x, const std::vector<int> &y) {
  cv::Mat labels(y, true);
  svm->train(cv::ml::TrainData::create(x, cv::ml::ROW_SAMPLE, labels));
}

} // namespace

std::string TrainingReport::text() const {
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(4);
  s << "samples: " << samples << " (balanced arm/background)\n";
  s << "cross-validation grid (accuracy):\n";
  for (const auto &g : grid)
    s << "  C=" << g.c << " gamma=" << g.gamma << "  accuracy=" << g.cv.accuracy()
      << "  precision=" << g.cv.precision() << "  recall=" << g.cv.recall() << "\n";
  s << "chosen: C=" << best.c << " gamma=" << best.gamma << "\n";
  s << "cross-validated accuracy: " << best.cv.accuracy() << "\n";
  s << "confusion matrix (rows: true, cols: predicted):\n";
  s << "                predicted arm  predicted background\n";
  s << "  true arm        " << best.cv.tp << "  " << best.cv.fn << "\n";
  s << "  true background " << best.cv.fp << "  " << best.cv.tn << "\n";
  s << "precision (arm): " << best.cv.precision() << "\n";
  s << "recall (arm): " << best.cv.recall() << "\n";
  s << "support vectors of the final model: " << support_vectors << "\n";
  s.precision(1);
  s << "training time: " << seconds << " s\n";
  return s.str();
}

SvmModel trainSvmModel(const PatchSamples &samples, const PatchFeatureConfig &features,
                       const SvmTrainingConfig &cfg, TrainingReport *report,
                       const ProgressFn &progress) {
  const auto t0 = std::chrono::steady_clock::now();
  const int N = samples.features.rows, d = kPatchFeatureCount;
  if (N < 2 * cfg.folds || samples.labels.size() != size_t(N))
    throw std::runtime_error("too few training samples (" + std::to_string(N) + ")");
  if (cfg.folds < 2)
    throw std::runtime_error("cross-validation needs at least 2 folds");
  SvmModel model;
  model.features = features;
  model.feature_mean.assign(d, 0.f);
  model.feature_inv_scale.assign(d, 1.f);
  for (int k = 0; k < d; ++k) {
    cv::Scalar m, sd;
    cv::meanStdDev(samples.features.col(k), m, sd);
    model.feature_mean[k] = float(m[0]);
    // A constant feature carries no information: keep it at zero rather than dividing by 0.
    model.feature_inv_scale[k] = sd[0] > 1e-9 ? float(1.0 / sd[0]) : 0.f;
  }
  cv::Mat x = samples.features.clone();
  model.standardise(x);

  // Stratified folds: shuffle each class and deal them out round-robin.
  std::mt19937 rng(cfg.seed);
  std::vector<int> fold(N);
  for (int cls : {kArmLabel, kBackgroundLabel}) {
    std::vector<int> idx;
    for (int i = 0; i < N; ++i)
      if (samples.labels[i] == cls)
        idx.push_back(i);
    std::shuffle(idx.begin(), idx.end(), rng);
    for (size_t k = 0; k < idx.size(); ++k)
      fold[idx[k]] = int(k % cfg.folds);
  }
  std::vector<double> gammas = cfg.gamma_grid;
  if (gammas.empty())
    gammas = {0.5 / d, 1.0 / d, 2.0 / d};
  if (cfg.kernel == cv::ml::SVM::LINEAR)
    gammas = {1.0};
  TrainingReport rep;
  const int total = int(cfg.c_grid.size() * gammas.size()) * cfg.folds + 1;
  int done = 0;
  for (double c : cfg.c_grid)
    for (double g : gammas) {
      GridResult gr;
      gr.c = c;
      gr.gamma = g;
      for (int f = 0; f < cfg.folds; ++f) {
        cv::Mat xt, xv;
        std::vector<int> yt, yv;
        for (int i = 0; i < N; ++i) {
          if (fold[i] == f) {
            xv.push_back(x.row(i));
            yv.push_back(samples.labels[i]);
          } else {
            xt.push_back(x.row(i));
            yt.push_back(samples.labels[i]);
          }
        }
        auto svm = makeSvm(cfg, c, g);
        train(svm, xt, yt);
        cv::Mat pred;
        svm->predict(xv, pred);
        for (int i = 0; i < xv.rows; ++i) {
          const bool p = std::lround(pred.at<float>(i)) == kArmLabel;
          const bool t = yv[i] == kArmLabel;
          (t ? (p ? gr.cv.tp : gr.cv.fn) : (p ? gr.cv.fp : gr.cv.tn))++;
        }
        if (progress) {
          std::ostringstream w;
          w << "cross-validation C=" << c << " gamma=" << g << " fold " << f + 1;
          progress(++done, total, w.str());
        }
      }
      rep.grid.push_back(gr);
      if (rep.grid.size() == 1 || gr.cv.accuracy() > rep.best.cv.accuracy())
        rep.best = gr;
    }
  model.svm = makeSvm(cfg, rep.best.c, rep.best.gamma);
  train(model.svm, x, samples.labels);
  if (progress)
    progress(++done, total, "final training");
  rep.samples = N;
  rep.support_vectors = model.svm->getSupportVectors().rows;
  rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (report)
    *report = rep;
  return model;
}

} // namespace sf
