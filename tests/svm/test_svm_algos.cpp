// Unit tests of the svmdetect algorithms (src/svm): features, the exact collapse, the model
// file, training inputs, geometry against exact truth, and the degenerate inputs.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <map>
#include <unistd.h>
#include <filesystem>
#include <fstream>
#include <random>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "svm/arm_branches.h"
#include "svm/arm_detector.h"
#include "svm/svm_training.h"
#include "svm/tube_scene.h"

namespace fsys = std::filesystem;

namespace {

std::string tmpPath(const std::string &name) {
  const fsys::path d = fsys::temp_directory_path() / ("sf-svm-test-" + std::to_string(getpid()));
  fsys::create_directories(d);
  return (d / name).string();
}

sf::TubeScene scene(unsigned seed, int w = 640, int h = 360, int style = -1) {
  sf::TubeSceneParams p;
  p.width = w, p.height = h, p.seed = seed;
  p.style = style >= 0 ? style : int(seed % 5);
  return sf::renderTubeScene(p);
}

std::vector<sf::LabelledImage> labelled(unsigned seed0, int n, int w = 640, int h = 360) {
  std::vector<sf::LabelledImage> v;
  for (int k = 0; k < n; ++k) {
    auto s = scene(seed0 + k, w, h);
    v.push_back({"s" + std::to_string(k), s.image, s.mask});
  }
  return v;
}

// A small model trained once and shared by the tests (a few seconds).
const sf::SvmModel &sharedModel(int kernel = cv::ml::SVM::POLY, double degree = 3) {
  static std::map<std::pair<int, double>, sf::SvmModel> cache;
  auto key = std::make_pair(kernel, degree);
  auto it = cache.find(key);
  if (it != cache.end())
    return it->second;
  sf::PatchFeatureConfig fc;
  sf::PatchSampling ps;
  ps.max_per_class = 600;
  auto samples = sf::samplePatches(labelled(100, 8), fc, ps);
  sf::SvmTrainingConfig tc;
  tc.kernel = kernel;
  tc.degree = degree;
  tc.c_grid = {1};
  tc.gamma_grid = {1.0 / sf::kPatchFeatureCount};
  tc.folds = 2;
  return cache[key] = sf::trainSvmModel(samples, fc, tc, nullptr);
}

// >= 10,000 patches from scenes not used for training, at random positions (so many are mixed
// and near the decision boundary), plus perturbed copies.
cv::Mat manyPatchFeatures(int n_target) {
  sf::PatchFeatureExtractor fx;
  cv::Mat all, f;
  std::mt19937 rng(7);
  unsigned seed = 500;
  while (all.rows < n_target) {
    auto s = scene(seed++);
    std::vector<cv::Point> tl;
    std::uniform_int_distribution<int> ux(0, s.image.cols - 25), uy(0, s.image.rows - 25);
    for (int k = 0; k < 1500; ++k)
      tl.push_back({ux(rng), uy(rng)});
    fx.compute(s.image, sf::PixelLayout::bgr(), tl, f);
    all.push_back(f);
  }
  return all;
}

// A model trained on tube scenes like the ones the geometry tests use (the shipped default
// model is trained on the project renderer's scenes, a different look).
const sf::SvmModel &tubeModel() {
  static const sf::SvmModel m = [] {
    sf::PatchSampling ps;
    ps.max_per_class = 1500;
    ps.candidates_per_image = 600;
    auto samples = sf::samplePatches(labelled(300, 10, 960, 540), {}, ps);
    sf::SvmTrainingConfig tc;
    tc.c_grid = {0.1};
    tc.gamma_grid = {1.0 / sf::kPatchFeatureCount};
    tc.folds = 2;
    return sf::trainSvmModel(samples, {}, tc, nullptr);
  }();
  return m;
}

} // namespace

TEST(PatchFeatures, NamesAndConfig) {
  EXPECT_EQ(int(sf::patchFeatureNames().size()), sf::kPatchFeatureCount);
  sf::PatchFeatureConfig c;
  EXPECT_NO_THROW(c.validate());
  c.patch_size = 4;
  EXPECT_THROW(c.validate(), std::invalid_argument);
  c.patch_size = 25, c.sample_step = 9;
  EXPECT_THROW(c.validate(), std::invalid_argument);
  c.sample_step = 6; // 5 samples per side: the minimum
  EXPECT_NO_THROW(c.validate());
  c.sample_step = 7; // 4 samples per side: too few for texture
  EXPECT_THROW(c.validate(), std::invalid_argument);
}

TEST(PatchFeatures, LayoutsAgreeAndBadInputIsRejected) {
  auto s = scene(3);
  sf::PatchFeatureExtractor fx;
  const auto grid = sf::PatchGrid::centred(s.image.cols, s.image.rows, 25, 25);
  cv::Mat fb, fr, fa, rgb, rgba;
  fx.computeGrid(s.image, sf::PixelLayout::bgr(), grid, fb);
  cv::cvtColor(s.image, rgb, cv::COLOR_BGR2RGB);
  fx.computeGrid(rgb, sf::PixelLayout::rgb(), grid, fr);
  cv::cvtColor(s.image, rgba, cv::COLOR_BGR2RGBA);
  fx.computeGrid(rgba, sf::PixelLayout{4, 0, 1, 2}, grid, fa);
  ASSERT_EQ(fb.rows, grid.count());
  EXPECT_EQ(cv::norm(fb, fr, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(fb, fa, cv::NORM_INF), 0.0);
  for (int r = 0; r < fb.rows; ++r)
    for (int k = 0; k < fb.cols; ++k)
      ASSERT_TRUE(std::isfinite(fb.at<float>(r, k)));
  cv::Mat f;
  EXPECT_THROW(fx.compute(s.image, sf::PixelLayout::bgr(), {{s.image.cols - 10, 0}}, f),
               std::out_of_range);
  cv::Mat grey(100, 100, CV_8UC1, cv::Scalar(3));
  EXPECT_THROW(fx.compute(grey, sf::PixelLayout::bgr(), {{0, 0}}, f), std::invalid_argument);
  // Uniform patches: every feature finite (no division by a zero variance).
  cv::Mat flat(50, 50, CV_8UC3, cv::Scalar(90, 90, 200));
  fx.compute(flat, sf::PixelLayout::bgr(), {{0, 0}, {20, 20}}, f);
  for (int k = 0; k < f.cols; ++k)
    EXPECT_TRUE(std::isfinite(f.at<float>(0, k))) << sf::patchFeatureNames()[k];
}

TEST(PatchGrid, CentredAndTooSmall) {
  auto g = sf::PatchGrid::centred(1920, 1080, 25, 25);
  EXPECT_EQ(g.cols, 76);
  EXPECT_EQ(g.rows, 43);
  EXPECT_EQ(g.origin_x, 10);
  EXPECT_EQ(g.origin_y, 2);
  EXPECT_EQ(sf::PatchGrid::centred(24, 100, 25, 25).count(), 0);
  EXPECT_EQ(sf::PatchGrid::centred(321, 25, 25, 25).count(), 12);
}

// The requirement: decisions identical to cv::ml::SVM::predict on >= 10,000 patches.
class CollapseTest : public ::testing::TestWithParam<std::pair<int, double>> {};

TEST_P(CollapseTest, DecisionsIdenticalToOpenCV) {
  const auto [kernel, degree] = GetParam();
  const sf::SvmModel &model = sharedModel(kernel, degree);
  sf::PatchClassifier cls(model);
  EXPECT_EQ(cls.collapsed(), kernel != cv::ml::SVM::RBF);
  cv::Mat feats = manyPatchFeatures(kernel == cv::ml::SVM::RBF ? 2000 : 10500);
  if (kernel != cv::ml::SVM::RBF) {
    ASSERT_GE(feats.rows, 10000);
  }
  std::vector<float> mine, ref;
  cls.scores(feats, mine);
  const int fallbacks = cls.lastFallbacks();
  cls.scoresOpenCV(feats, ref);
  cv::Mat stdf = feats.clone(), labels;
  model.standardise(stdf);
  model.svm->predict(stdf, labels);
  int arm = 0, differ = 0;
  double maxdiff = 0, maxabs = 0;
  for (int i = 0; i < feats.rows; ++i) {
    const bool p = std::lround(labels.at<float>(i)) == sf::kArmLabel;
    arm += p;
    differ += (mine[i] > 0) != p;
    maxabs = std::max(maxabs, double(std::abs(ref[i])));
    if (std::abs(mine[i]) >= cls.margin())
      maxdiff = std::max(maxdiff, double(std::abs(mine[i] - ref[i])));
  }
  EXPECT_EQ(differ, 0);
  // Both classes occur, so the test can fail in both directions.
  EXPECT_GT(arm, feats.rows / 20);
  EXPECT_LT(arm, feats.rows - feats.rows / 20);
  // The collapsed value is the decision value itself (to float rounding), not just its sign.
  EXPECT_LE(maxdiff, 1e-4 * (1 + maxabs));
  EXPECT_LT(fallbacks, feats.rows / 100);
  RecordProperty("patches", feats.rows);
  RecordProperty("fallbacks", fallbacks);
}

INSTANTIATE_TEST_SUITE_P(Kernels, CollapseTest,
                         ::testing::Values(std::make_pair(int(cv::ml::SVM::POLY), 3.0),
                                           std::make_pair(int(cv::ml::SVM::POLY), 2.0),
                                           std::make_pair(int(cv::ml::SVM::LINEAR), 1.0),
                                           std::make_pair(int(cv::ml::SVM::RBF), 0.0)));

TEST(ModelFile, RoundTripAndOpenCVCompatible) {
  const sf::SvmModel &m = sharedModel();
  const std::string path = tmpPath("roundtrip.yml");
  sf::SvmModel copy = m;
  copy.provenance = "unit test";
  sf::saveSvmModel(copy, path);
  sf::SvmModel back = sf::loadSvmModel(path);
  EXPECT_EQ(back.features.patch_size, 25);
  EXPECT_EQ(back.provenance, "unit test");
  cv::Mat f = manyPatchFeatures(1000);
  std::vector<float> a, b;
  sf::PatchClassifier(m).scores(f, a);
  sf::PatchClassifier(back).scores(f, b);
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i)
    ASSERT_FLOAT_EQ(a[i], b[i]);
  // OpenCV's own loader reads the SVM part of the same file.
  auto svm = cv::ml::SVM::load(path);
  ASSERT_TRUE(svm && svm->isTrained());
  EXPECT_EQ(svm->getSupportVectors().rows, m.svm->getSupportVectors().rows);
}

static std::string readAll(const std::string &p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

static void writeAll(const std::string &p, const std::string &s) {
  std::ofstream(p, std::ios::binary) << s;
}

static std::string loadError(const std::string &path) {
  try {
    sf::loadSvmModel(path);
  } catch (const std::runtime_error &e) {
    return e.what();
  }
  return "";
}

TEST(ModelFile, BadFilesGiveClearErrors) {
  const std::string good = tmpPath("good.yml");
  sf::saveSvmModel(sharedModel(), good);
  const std::string text = readAll(good);

  EXPECT_NE(loadError(tmpPath("missing.yml")).find("cannot open"), std::string::npos);

  const std::string trunc = tmpPath("trunc.yml");
  writeAll(trunc, text.substr(0, text.size() / 2));
  const std::string e1 = loadError(trunc);
  EXPECT_FALSE(e1.empty());
  EXPECT_NE(e1.find(trunc), std::string::npos) << e1;

  const std::string tail = tmpPath("tail.yml"); // cut inside the sf_svm_model section
  writeAll(tail, text.substr(0, text.find("feature_mean")));
  EXPECT_FALSE(loadError(tail).empty());

  const std::string garbage = tmpPath("garbage.yml");
  writeAll(garbage, "\x01\x02 not yaml at all {{{\n");
  EXPECT_FALSE(loadError(garbage).empty());

  const std::string plain = tmpPath("plain-opencv.yml"); // an OpenCV SVM without our section
  sharedModel().svm->save(plain);
  EXPECT_NE(loadError(plain).find("not an svmdetect model"), std::string::npos);

  auto replaced = [&](const std::string &from, const std::string &to) {
    std::string t = text;
    const size_t pos = t.find(from);
    EXPECT_NE(pos, std::string::npos) << from;
    t.replace(pos, from.size(), to);
    const std::string p = tmpPath("edited.yml");
    writeAll(p, t);
    return loadError(p);
  };
  EXPECT_NE(replaced("feature_version: 1", "feature_version: 2").find("feature version"),
            std::string::npos);
  EXPECT_NE(replaced("format_version: 1", "format_version: 7").find("format version"),
            std::string::npos);
  EXPECT_NE(replaced("n_features: 30", "n_features: 31").find("features"), std::string::npos);
  EXPECT_NE(replaced("patch_size: 25", "patch_size: 3").find("patch size"), std::string::npos);
  EXPECT_NE(replaced("var_count: 30", "var_count: 12").find("features"), std::string::npos);
}

TEST(Training, FolderInputsAndErrors) {
  const fsys::path root = tmpPath("data");
  fsys::remove_all(root);
  fsys::create_directories(root / "empty");
  EXPECT_THROW(sf::loadImageMaskFolder((root / "empty").string()), std::runtime_error);
  EXPECT_THROW(sf::loadImageMaskFolder((root / "nonexistent").string()), std::runtime_error);

  // Layout 1: X.png + X_mask.png
  fsys::create_directories(root / "flat");
  auto s = scene(11);
  cv::imwrite((root / "flat" / "a.png").string(), s.image);
  cv::imwrite((root / "flat" / "a_mask.png").string(), s.mask);
  auto v = sf::loadImageMaskFolder((root / "flat").string());
  ASSERT_EQ(v.size(), 1u);
  EXPECT_EQ(cv::norm(v[0].mask, s.mask, cv::NORM_INF), 0.0);
  // Layout 2: images/ + masks/
  fsys::create_directories(root / "split" / "images");
  fsys::create_directories(root / "split" / "masks");
  cv::imwrite((root / "split" / "images" / "a.png").string(), s.image);
  cv::imwrite((root / "split" / "masks" / "a.png").string(), s.mask);
  EXPECT_EQ(sf::loadImageMaskFolder((root / "split").string()).size(), 1u);
  // Layout 3: frames/ + masks/ (the synthetic dataset exporter)
  fsys::create_directories(root / "export" / "frames");
  fsys::create_directories(root / "export" / "masks");
  cv::imwrite((root / "export" / "frames" / "000000.png").string(), s.image);
  cv::imwrite((root / "export" / "masks" / "000000.png").string(), s.mask);
  EXPECT_EQ(sf::loadImageMaskFolder((root / "export").string()).size(), 1u);

  // Missing mask, wrong-size mask.
  cv::imwrite((root / "flat" / "b.png").string(), s.image);
  EXPECT_THROW(sf::loadImageMaskFolder((root / "flat").string()), std::runtime_error);
  cv::Mat small;
  cv::resize(s.mask, small, cv::Size(320, 180));
  cv::imwrite((root / "flat" / "b_mask.png").string(), small);
  try {
    sf::loadImageMaskFolder((root / "flat").string());
    ADD_FAILURE() << "wrong-size mask accepted";
  } catch (const std::runtime_error &e) {
    EXPECT_NE(std::string(e.what()).find("320x180"), std::string::npos) << e.what();
  }

  // Masks with only one class cannot train a classifier.
  std::vector<sf::LabelledImage> none = {{"n", s.image, cv::Mat::zeros(s.mask.size(), CV_8U)}};
  EXPECT_THROW(sf::samplePatches(none, {}, {}), std::runtime_error);
  EXPECT_THROW(sf::samplePatches({}, {}, {}), std::runtime_error);
}

TEST(Training, BalancedSamplesAndReport) {
  sf::PatchSampling ps;
  ps.max_per_class = 300;
  auto samples = sf::samplePatches(labelled(200, 4), {}, ps);
  const long arm = std::count(samples.labels.begin(), samples.labels.end(), sf::kArmLabel);
  EXPECT_EQ(arm * 2, long(samples.labels.size()));
  EXPECT_GT(samples.mixed_discarded, 0);
  sf::SvmTrainingConfig tc;
  tc.c_grid = {0.1, 1};
  tc.gamma_grid = {1.0 / 30};
  tc.folds = 3;
  sf::TrainingReport rep;
  int calls = 0;
  auto m =
      sf::trainSvmModel(samples, {}, tc, &rep, [&](int, int, const std::string &) { ++calls; });
  EXPECT_EQ(calls, 2 * 3 + 1);
  EXPECT_EQ(rep.grid.size(), 2u);
  EXPECT_EQ(rep.best.cv.total(), long(samples.labels.size()));
  EXPECT_GT(rep.best.cv.accuracy(), 0.9);
  EXPECT_NE(rep.text().find("confusion matrix"), std::string::npos);
  EXPECT_TRUE(m.svm->isTrained());
}

namespace {

// Geometry against exact truth. Scores from the classifier on a rendered scene.
struct GeomErrors {
  double lateral_mm_median = 1e9, depth_err_frame = 1e9, diam_err_median = 1e9;
  bool found = false, has_3d = false;
};

GeomErrors geometryErrors(const sf::TubeScene &s, const sf::ArmDetection &d) {
  GeomErrors e;
  e.found = d.geometry.found;
  e.has_3d = d.geometry.has_3d;
  if (!e.has_3d)
    return e;
  std::vector<cv::Point2d> bb;
  for (auto &b : s.backbone)
    bb.push_back(s.camera.project(b));
  std::vector<double> lat, diam;
  double z = 0, zt = 0;
  for (size_t i = 0; i < d.geometry.centerline.size(); ++i) {
    const cv::Point2d p = d.geometry.centerline[i];
    double best = 1e30;
    cv::Point3d bt;
    for (size_t k = 0; k + 1 < bb.size(); ++k) {
      const cv::Point2d dd = bb[k + 1] - bb[k];
      const double t = std::clamp((p - bb[k]).dot(dd) / std::max(1e-12, dd.dot(dd)), 0.0, 1.0);
      const double dist = cv::norm(p - (bb[k] + t * dd));
      if (dist < best)
        best = dist, bt = s.backbone[k] + t * (s.backbone[k + 1] - s.backbone[k]);
    }
    lat.push_back(best * bt.z / s.camera.fx);
    z += d.geometry.centerline_3d[i].z;
    zt += bt.z;
    if (d.geometry.measured[i])
      diam.push_back(std::abs(d.geometry.diameter_px[i] - s.camera.fx * s.diameter_mm / bt.z) /
                     (s.camera.fx * s.diameter_mm / bt.z));
  }
  std::nth_element(lat.begin(), lat.begin() + lat.size() / 2, lat.end());
  e.lateral_mm_median = lat[lat.size() / 2];
  e.depth_err_frame = std::abs(z - zt) / zt;
  if (!diam.empty()) {
    std::nth_element(diam.begin(), diam.begin() + diam.size() / 2, diam.end());
    e.diam_err_median = diam[diam.size() / 2];
  }
  return e;
}

} // namespace

TEST(Geometry, StraightTubeAtKnownDistances) {
  // A straight fronto-parallel tube crossing the frame at 40, 70 and 100 mm.
  sf::ArmDetector det(tubeModel(), 0);
  for (double z : {40.0, 70.0, 100.0}) {
    sf::TubeSceneParams p;
    p.width = 960, p.height = 540, p.seed = 77, p.rings = false;
    const auto cam = sf::CameraModel::fromFov(p.width, p.height, p.hfov_deg);
    const double half = 0.6 * p.width / cam.fx * z;
    for (double x = -half; x <= half; x += 1.0)
      p.backbone.push_back({x, 0.15 * x, z});
    auto s = sf::renderTubeScene(p);
    sf::ArmDetection d;
    sf::ArmGeometryConfig gc;
    det.detect(s.image, sf::PixelLayout::bgr(), s.camera, gc, d);
    auto e = geometryErrors(s, d);
    ASSERT_TRUE(e.has_3d) << z;
    // Goals of the issue: distance within 5 %, centre line within 1 mm.
    EXPECT_LE(e.depth_err_frame, 0.05) << "z=" << z;
    EXPECT_LE(e.lateral_mm_median, 1.0) << "z=" << z;
    EXPECT_LE(e.diam_err_median, 0.05) << "z=" << z;
    EXPECT_NEAR(d.geometry.distance_mm, z, 0.05 * z);
    EXPECT_GT(d.geometry.confidence, 0.3);
  }
}

// A horizontal tube lit from the camera (matte: brightness ~ cos(normal, view) =
// sqrt(1 - (u/r)^2), black at the silhouette) over a dark red background, given its true patch
// labels: the measured diameter must be the true one, not the width of the bright core (the old
// step detector sat 4-6 px inside each side on such profiles).
TEST(Geometry, LimbDarkenedTubeEdges) {
  const int W = 960, H = 540, P = 25;
  for (double r : {40.0, 70.0}) {
    for (int bg : {12, 60}) { // background darker than the lit core, and brighter than the limb
      const double yc = 270.3;
      cv::Mat img(H, W, CV_8UC3), mask(H, W, CV_8U);
      cv::RNG rng(5);
      for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
          const double u = (y + 0.5 - yc) / r; // pixel centre, edge-based
          const bool in = std::abs(u) < 1;
          const double c = in ? std::sqrt(1 - u * u) : 0;
          const double n = rng.gaussian(1.5);
          img.at<cv::Vec3b>(y, x) = in ? cv::Vec3b(cv::saturate_cast<uchar>(170 * c + n),
                                                   cv::saturate_cast<uchar>(180 * c + n),
                                                   cv::saturate_cast<uchar>(175 * c + n))
                                       : cv::Vec3b(cv::saturate_cast<uchar>(bg * 0.4 + n),
                                                   cv::saturate_cast<uchar>(bg * 0.4 + n),
                                                   cv::saturate_cast<uchar>(bg + n));
          mask.at<uchar>(y, x) = in ? 255 : 0;
        }
      const auto g = sf::PatchGrid::centred(W, H, P, P);
      std::vector<float> sc(g.count());
      for (int rr = 0; rr < g.rows; ++rr)
        for (int cc = 0; cc < g.cols; ++cc) {
          const cv::Rect rc = g.rect(rr, cc);
          sc[rr * g.cols + cc] = cv::countNonZero(mask(rc)) * 2 > rc.area() ? 1.f : -1.f;
        }
      sf::ArmGeometryEstimator est;
      sf::ArmGeometry geo;
      est.estimate(sc, g, img, sf::PixelLayout::bgr(), sf::CameraModel(), {}, geo);
      ASSERT_TRUE(geo.found);
      std::vector<double> d;
      for (size_t i = 0; i < geo.diameter_px.size(); ++i)
        if (geo.measured[i])
          d.push_back(geo.diameter_px[i]);
      ASSERT_GE(d.size(), 10u);
      std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
      // Within 3 % of the diameter (the distance goal is 5 %; the old step detector was 6-10 %
      // too narrow here). The limb search works on whole pixels: about 1 px per side.
      EXPECT_NEAR(d[d.size() / 2], 2 * r, 0.03 * 2 * r) << "r=" << r << " bg=" << bg;
      cv::Mat m = sf::armMask(geo, g, img.size());
      const double iou = double(cv::countNonZero(m & mask)) / cv::countNonZero(m | mask);
      EXPECT_GE(iou, 0.95) << "r=" << r << " bg=" << bg;
    }
  }
}

// Two candidate regions: a larger one without ring-band patches (an instrument shaft) and the
// arm with them. The arm is kept unless the other is more than ring_region_weight times larger.
TEST(Geometry, RingBandsChooseTheArmRegion) {
  const int W = 960, H = 540, P = 25;
  const auto g = sf::PatchGrid::centred(W, H, P, P);
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(40, 40, 120));
  std::vector<float> sc(g.count(), -1.f);
  std::vector<unsigned char> ring(g.count(), 0);
  for (int c = 2; c < 30; ++c) // arm: rows 5-7, columns 2..29, one ring column
    for (int r = 5; r <= 7; ++r) {
      sc[r * g.cols + c] = 1.f;
      ring[r * g.cols + c] = c == 15;
    }
  for (int c = 2; c < 36; ++c) // shaft: rows 14-17, columns 2..35 (136 > 84 patches)
    for (int r = 14; r <= 17; ++r)
      sc[r * g.cols + c] = 1.f;
  sf::ArmGeometryEstimator est;
  sf::ArmGeometry geo;
  sf::ArmGeometryConfig cfg;
  cfg.smoothing = 0;
  est.estimate(sc, g, img, sf::PixelLayout::bgr(), sf::CameraModel(), cfg, geo, &ring);
  ASSERT_TRUE(geo.found);
  EXPECT_EQ(geo.region_patches, 84);
  EXPECT_EQ(geo.region.at<uchar>(6, 10), 1);
  // Without ring evidence the larger region wins, as before.
  est.estimate(sc, g, img, sf::PixelLayout::bgr(), sf::CameraModel(), cfg, geo);
  EXPECT_EQ(geo.region_patches, 136);
  cfg.ring_region_weight = 1;
  est.estimate(sc, g, img, sf::PixelLayout::bgr(), sf::CameraModel(), cfg, geo, &ring);
  EXPECT_EQ(geo.region_patches, 136);
}

// A tube ending inside the image (round cap at x = 700) whose last 150 px the classifier only
// half finds (its dark end: the region narrows to the middle rows). The line must end where the
// backbone ends, a radius before the tip, so the mask reaches the tip; the diameter rule alone
// cut it where the narrowing starts.
TEST(Geometry, NarrowingDarkEndIsNotCutShort) {
  const int W = 1000, H = 550, P = 25;
  const double yc = 275, r = 75, tip = 700;
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(20, 20, 50)), mask = cv::Mat::zeros(H, W, CV_8U);
  cv::rectangle(mask, cv::Point(0, int(yc - r)), cv::Point(int(tip - r), int(yc + r) - 1),
                cv::Scalar(255), -1);
  cv::circle(mask, cv::Point(int(tip - r), int(yc)), int(r), cv::Scalar(255), -1);
  img.setTo(cv::Scalar(150, 160, 170), mask);
  const auto g = sf::PatchGrid::centred(W, H, P, P);
  std::vector<float> sc(g.count());
  for (int rr = 0; rr < g.rows; ++rr)
    for (int cc = 0; cc < g.cols; ++cc) {
      const cv::Rect rc = g.rect(rr, cc);
      bool arm = cv::countNonZero(mask(rc)) * 2 > rc.area();
      // Beyond x = 550 only the cells within 1.5 cells of the axis are found.
      if (rc.x >= 550 && std::abs(rc.y + 0.5 * P - yc) > 1.5 * P)
        arm = false;
      sc[rr * g.cols + cc] = arm ? 1.f : -1.f;
    }
  sf::ArmGeometryEstimator est;
  sf::ArmGeometry geo;
  est.estimate(sc, g, img, sf::PixelLayout::bgr(), sf::CameraModel(), {}, geo);
  ASSERT_TRUE(geo.found);
  ASSERT_GE(geo.centerline.size(), 2u);
  const double xe = std::max(geo.centerline.front().x, geo.centerline.back().x);
  // The backbone ends a radius before the tip (x = 625): within a quarter radius of it (the
  // diameter rule alone ended the line at x = 574 here).
  EXPECT_NEAR(xe, tip - r, 0.25 * r) << "line end at x = " << xe;
  cv::Mat m = sf::armMask(geo, g, img.size());
  const double iou = double(cv::countNonZero(m & mask)) / cv::countNonZero(m | mask);
  EXPECT_GE(iou, 0.85);
}

// Region-level splitting: a T (a shaft touching the arm from the side) and an X (a shaft
// crossing it), on a 40 x 24 cell grid. The arm: rows 8-13, all columns, ring bands in columns
// 6, 30 and (for the X) 12; the shaft: columns 18-21.
namespace {
struct CellScene {
  cv::Mat region, arm, shaft;
  std::vector<unsigned char> ring;
};
CellScene cellScene(bool crossing, bool rings) {
  const int R = 24, C = 40;
  CellScene s;
  s.region = cv::Mat::zeros(R, C, CV_8U);
  s.arm = cv::Mat::zeros(R, C, CV_8U);
  s.shaft = cv::Mat::zeros(R, C, CV_8U);
  s.ring.assign(R * C, 0);
  for (int r = 8; r <= 13; ++r)
    for (int c = 0; c < C; ++c) {
      s.arm.at<uchar>(r, c) = 1;
      s.ring[r * C + c] = rings && (c == 6 || c == 30 || (crossing && c == 12));
    }
  for (int r = 0; r < (crossing ? R : 8); ++r)
    for (int c = 18; c <= 21; ++c)
      s.shaft.at<uchar>(r, c) = 1;
  s.region = s.arm | s.shaft;
  if (crossing) // the shaft is in front: the arm's crossing cells are shaft
    s.arm.setTo(0, s.shaft);
  return s;
}
} // namespace

TEST(ArmBranches, ShaftTouchingTheArmIsSplitOff) {
  CellScene s = cellScene(false, true);
  sf::ArmBranchSplitter sp;
  cv::Mat reg = s.region.clone();
  const sf::ArmBranchResult r = sp.split(reg, &s.ring);
  EXPECT_EQ(r.ends, 3);
  EXPECT_EQ(r.rings_crossed, 2);
  EXPECT_NEAR(r.diameter_cells, 6, 1.5);
  // Every arm cell kept; the shaft removed beyond half a diameter of detour (3 cells) from the
  // arm, i.e. rows 0..5 at least.
  EXPECT_EQ(cv::countNonZero(reg & s.arm), cv::countNonZero(s.arm));
  EXPECT_EQ(cv::countNonZero(reg(cv::Rect(18, 0, 4, 6))), 0);
  EXPECT_GT(r.removed_cells, 20);
  // Without ring evidence the longest path (the arm, 40 cells against 8 + 20) is kept too.
  reg = s.region.clone();
  sp.split(reg, nullptr);
  EXPECT_EQ(cv::countNonZero(reg & s.arm), cv::countNonZero(s.arm));
  EXPECT_EQ(cv::countNonZero(reg(cv::Rect(18, 0, 4, 6))), 0);
}

TEST(ArmBranches, PlainTubesAreUntouched) {
  // A thick arc (a bending tube) and a straight tube leaving two borders: no branch.
  cv::Mat arc = cv::Mat::zeros(24, 40, CV_8U);
  cv::ellipse(arc, {20, 30}, {18, 18}, 0, 180, 360, cv::Scalar(1), 5);
  cv::Mat reg = arc.clone();
  sf::ArmBranchSplitter sp;
  sf::ArmBranchResult r = sp.split(reg, nullptr);
  EXPECT_EQ(r.removed_cells, 0);
  EXPECT_EQ(cv::countNonZero(reg != arc), 0);
  cv::Mat bar = cv::Mat::zeros(24, 40, CV_8U);
  bar(cv::Rect(0, 5, 40, 9)).setTo(1);
  reg = bar.clone();
  r = sp.split(reg, nullptr);
  EXPECT_EQ(r.ends, 2);
  EXPECT_EQ(cv::countNonZero(reg != bar), 0);
}

TEST(ArmBranches, CrossingShaftIsRemovedAndItsCrossingMarkedOccluded) {
  CellScene s = cellScene(true, true);
  sf::ArmBranchSplitter sp;
  cv::Mat reg = s.region.clone();
  const sf::ArmBranchResult r = sp.split(reg, &s.ring);
  EXPECT_EQ(r.ends, 4);
  EXPECT_EQ(r.rings_crossed, 3);
  // Lab means per cell: a dark pink arm, a bright shaft.
  cv::Mat colour(24 * 40, 3, CV_32F);
  for (int i = 0; i < 24 * 40; ++i) {
    const bool shaft = s.shaft.data[i];
    colour.at<float>(i, 0) = shaft ? 0.95f : 0.3f;
    colour.at<float>(i, 1) = shaft ? 0.0f : 0.1f;
    colour.at<float>(i, 2) = shaft ? 0.1f : 0.02f;
  }
  cv::Mat occ;
  const int n = sf::occluderCells(s.region, reg, colour, r.diameter_cells, 0.1, occ);
  // Exactly the shaft cells left in the region: the crossing and the stubs next to it.
  EXPECT_EQ(n, cv::countNonZero(reg & s.shaft));
  EXPECT_EQ(cv::countNonZero(occ & s.arm), 0);
  EXPECT_EQ(cv::countNonZero(occ(cv::Rect(18, 8, 4, 6))), 24);
  // Same colour: nothing can be told apart, nothing is marked.
  colour.setTo(0.5f);
  EXPECT_EQ(sf::occluderCells(s.region, reg, colour, r.diameter_cells, 0.1, occ), 0);
}

// The whole geometry on an image of the X: the centre line runs straight through the crossing,
// the mask leaves the shaft out, and no sample behind the shaft counts as measured.
TEST(Geometry, ArmCrossedByAShaftIsBridged) {
  const int P = 25, W = 40 * P, H = 24 * P;
  const auto g = sf::PatchGrid::centred(W, H, P, P);
  ASSERT_EQ(g.cols, 40);
  ASSERT_EQ(g.rows, 24);
  CellScene s = cellScene(true, true);
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(30, 30, 60));
  cv::Mat truth = cv::Mat::zeros(H, W, CV_8U);
  img(cv::Rect(0, 8 * P, W, 6 * P)).setTo(cv::Scalar(90, 80, 160));
  truth(cv::Rect(0, 8 * P, W, 6 * P)).setTo(255);
  img(cv::Rect(18 * P, 0, 4 * P, H)).setTo(cv::Scalar(245, 250, 250));
  truth(cv::Rect(18 * P, 0, 4 * P, H)).setTo(0);
  std::vector<float> sc(g.count());
  cv::Mat colour(g.count(), 3, CV_32F);
  for (int i = 0; i < g.count(); ++i) {
    sc[i] = s.region.data[i] ? 1.f : -1.f;
    const bool shaft = s.shaft.data[i];
    colour.at<float>(i, 0) = shaft ? 0.97f : 0.4f;
    colour.at<float>(i, 1) = shaft ? 0.0f : 0.12f;
    colour.at<float>(i, 2) = shaft ? 0.0f : 0.05f;
  }
  sf::ArmGeometryEstimator est;
  sf::ArmGeometry geo;
  sf::ArmGeometryConfig cfg;
  est.estimate(sc, g, img, sf::PixelLayout::bgr(), sf::CameraModel(), cfg, geo, &s.ring, &colour);
  ASSERT_TRUE(geo.found);
  ASSERT_FALSE(geo.centerline.empty());
  EXPECT_EQ(geo.region_patches, 2 * 18 * 6);
  // The axis is y = 275; the two end samples, continued to the image border along the end
  // tangent, are not checked (they are off by up to 26 px here with or without the shaft).
  for (size_t i = 1; i + 1 < geo.centerline.size(); ++i) {
    EXPECT_NEAR(geo.centerline[i].y, 11 * P, 0.1 * 6 * P) << i << " x " << geo.centerline[i].x;
    const double x = geo.centerline[i].x;
    if (x > 18 * P + 2 && x < 22 * P - 2) {
      EXPECT_FALSE(geo.measured[i]) << i;
    }
  }
  cv::Mat m = sf::armMask(geo, g, img.size());
  const double iou = double(cv::countNonZero(m & truth)) / cv::countNonZero(m | truth);
  EXPECT_GE(iou, 0.9);
  // Without the colour the shaft's crossing stays in the mask (what the split alone does).
  est.estimate(sc, g, img, sf::PixelLayout::bgr(), sf::CameraModel(), cfg, geo, &s.ring);
  cv::Mat m2 = sf::armMask(geo, g, img.size());
  EXPECT_GT(cv::countNonZero(m2), cv::countNonZero(m));
}

TEST(Geometry, RandomCurvedScenes) {
  sf::ArmDetector det(tubeModel(), 0);
  int ok = 0;
  for (unsigned seed = 900; seed < 906; ++seed) {
    auto s = scene(seed, 960, 540);
    sf::ArmDetection d;
    det.detect(s.image, sf::PixelLayout::bgr(), s.camera, {}, d);
    auto e = geometryErrors(s, d);
    ASSERT_TRUE(e.found) << seed;
    if (e.has_3d && e.depth_err_frame <= 0.05 && e.lateral_mm_median <= 1.0)
      ++ok;
    cv::Mat m = sf::armMask(d.geometry, d.grid, s.image.size());
    const double iou = double(cv::countNonZero(m & s.mask)) / cv::countNonZero(m | s.mask);
    EXPECT_GE(iou, 0.85) << seed;
  }
  EXPECT_GE(ok, 5);
}

TEST(Geometry, EmptyFullAndTinyFrames) {
  sf::ArmDetector det(tubeModel(), 0);
  sf::ArmDetection d;
  // No arm in view: correct empty result.
  sf::TubeSceneParams p;
  p.arm = false;
  p.seed = 5;
  auto bg = sf::renderTubeScene(p);
  det.detect(bg.image, sf::PixelLayout::bgr(), bg.camera, {}, d);
  EXPECT_FALSE(d.geometry.found);
  EXPECT_TRUE(d.geometry.centerline.empty());
  // All arm: a region, but no centre line or distance (nothing to measure across).
  sf::TubeSceneParams q;
  q.seed = 6, q.rings = false;
  const auto cam = sf::CameraModel::fromFov(q.width, q.height, q.hfov_deg);
  for (double x = -60; x <= 60; x += 1)
    q.backbone.push_back({x, 0, 6.0});
  q.diameter_mm = 11.0; // fills the view at 6 mm
  (void)cam;
  auto full = sf::renderTubeScene(q);
  ASSERT_GT(cv::countNonZero(full.mask), 0.97 * full.mask.total());
  det.detect(full.image, sf::PixelLayout::bgr(), full.camera, {}, d);
  EXPECT_TRUE(d.geometry.found);
  EXPECT_TRUE(d.geometry.centerline.empty());
  EXPECT_FALSE(d.geometry.has_3d);
  // Frames smaller than a patch, and 1x1: no grid, no arm, no exception.
  for (cv::Size sz : {cv::Size(24, 24), cv::Size(1, 1), cv::Size(400, 20)}) {
    cv::Mat tiny(sz, CV_8UC3, cv::Scalar(200, 200, 200));
    EXPECT_NO_THROW(det.detect(tiny, sf::PixelLayout::bgr(), bg.camera, {}, d));
    EXPECT_EQ(d.grid.count(), 0);
    EXPECT_FALSE(d.geometry.found);
  }
  // Odd width (321 px): works.
  cv::Mat odd = scene(12, 321, 200).image;
  EXPECT_NO_THROW(det.detect(odd, sf::PixelLayout::bgr(), sf::CameraModel(), {}, d));
  EXPECT_EQ(d.grid.cols, 12);
}

TEST(Geometry, RingPlausibility) {
  sf::ArmDetector det(tubeModel(), 0);
  auto s = scene(901, 960, 540);
  sf::ArmDetection d;
  det.detect(s.image, sf::PixelLayout::bgr(), s.camera, {}, d);
  ASSERT_TRUE(d.geometry.has_3d);
  EXPECT_EQ(sf::armRingPlausibility(d.geometry, {}), -1);
  // True ring positions: on the backbone (projected), at their true depth.
  std::vector<sf::RingObservation> good, off_line, off_depth;
  for (size_t k : {size_t(10), s.backbone.size() / 2}) {
    sf::RingObservation o;
    o.center_px = s.camera.project(s.backbone[k]);
    o.has_depth = true;
    o.depth_mm = s.backbone[k].z;
    // Only rings that are in the image.
    if (o.center_px.x < 0 || o.center_px.y < 0 || o.center_px.x > 960 || o.center_px.y > 540)
      continue;
    good.push_back(o);
    sf::RingObservation a = o;
    a.center_px += cv::Point2d(300, 300);
    off_line.push_back(a);
    sf::RingObservation b = o;
    b.depth_mm *= 1.4;
    off_depth.push_back(b);
  }
  ASSERT_FALSE(good.empty());
  EXPECT_GT(sf::armRingPlausibility(d.geometry, good), 0.6);
  EXPECT_LT(sf::armRingPlausibility(d.geometry, off_line), 0.2);
  EXPECT_LT(sf::armRingPlausibility(d.geometry, off_depth), 0.2);
}

TEST(Geometry, OverlappingStride) {
  sf::ArmDetector det(tubeModel(), 12);
  auto s = scene(903, 960, 540);
  sf::ArmDetection d;
  det.detect(s.image, sf::PixelLayout::bgr(), s.camera, {}, d);
  EXPECT_EQ(d.grid.stride, 12);
  EXPECT_EQ(d.grid.cols, (960 - 25) / 12 + 1);
  ASSERT_TRUE(d.geometry.has_3d);
  cv::Mat m = sf::armMask(d.geometry, d.grid, s.image.size());
  const double iou = double(cv::countNonZero(m & s.mask)) / cv::countNonZero(m | s.mask);
  EXPECT_GE(iou, 0.85);
  EXPECT_THROW(sf::ArmDetector(tubeModel(), 1000), std::invalid_argument);
}

// The command-line tool: an empty folder is a clear error; a small folder trains a model that
// the element's loader accepts, with a report.
// Hard-sample mining adds only patches the model gets wrong (or nearly), with the mask's label,
// at most max_per_class of each, and retraining on them does not lose accuracy on those images.
TEST(Training, HardSampleMining) {
  const sf::SvmModel &m = sharedModel();
  const auto imgs = labelled(200, 4); // another appearance draw than the model's training scenes
  sf::PatchSamples samples;
  samples.features = cv::Mat(0, sf::kPatchFeatureCount, CV_32F);
  sf::HardSampleMining mining;
  mining.rounds = 1, mining.max_per_class = 40, mining.margin = 0.5;
  const sf::MiningReport r = sf::mineHardSamples(imgs, m, sf::PatchSampling(), mining, samples);
  EXPECT_LE(r.added_background, 40);
  EXPECT_LE(r.added_arm, 40);
  EXPECT_EQ(r.added_background, std::min(r.hard_background, 40L));
  EXPECT_EQ(r.added_arm, std::min(r.hard_arm, 40L));
  ASSERT_EQ(samples.features.rows, int(r.added_background + r.added_arm));
  ASSERT_GT(samples.features.rows, 0) << "the small model makes no mistakes to mine";
  sf::PatchClassifier cls(m);
  std::vector<float> sc;
  cls.scores(samples.features, sc);
  for (int i = 0; i < samples.features.rows; ++i) {
    if (samples.labels[i] == sf::kBackgroundLabel)
      EXPECT_GT(sc[i], -0.5f) << i; // called arm, or within the margin of it
    else
      EXPECT_LT(sc[i], 0.5f) << i;
  }
  // Mining with margin 0 adds only misclassified patches.
  sf::PatchSamples strict;
  strict.features = cv::Mat(0, sf::kPatchFeatureCount, CV_32F);
  mining.margin = 0;
  const sf::MiningReport r0 = sf::mineHardSamples(imgs, m, sf::PatchSampling(), mining, strict);
  EXPECT_LE(r0.hard_background + r0.hard_arm, r.hard_background + r.hard_arm);
  cls.scores(strict.features, sc);
  for (int i = 0; i < strict.features.rows; ++i)
    EXPECT_EQ(sc[i] > 0, strict.labels[i] == sf::kBackgroundLabel) << i;
}

TEST(TrainTool, EmptyFolderAndSmallRun) {
  const char *build = std::getenv("SF_BUILD_DIR");
  if (!build)
    GTEST_SKIP() << "SF_BUILD_DIR not set (run through meson test)";
  const std::string tool = std::string(build) + "/tools/svm/sf-svm-train";
  if (!fsys::exists(tool))
    GTEST_SKIP() << "tools not built (-Dtools=false)";
  const fsys::path root = tmpPath("tool");
  fsys::remove_all(root);
  fsys::create_directories(root / "empty");
  const std::string err = (root / "err.txt").string();
  int rc = std::system((tool + " --quiet --data " + (root / "empty").string() + " --out " +
                        (root / "m.yml").string() + " 2>" + err)
                           .c_str());
  EXPECT_NE(rc, 0);
  std::ifstream ef(err);
  const std::string msg((std::istreambuf_iterator<char>(ef)), {});
  EXPECT_NE(msg.find("no image + mask pairs"), std::string::npos) << msg;
  EXPECT_FALSE(fsys::exists(root / "m.yml"));

  fsys::create_directories(root / "data" / "images");
  fsys::create_directories(root / "data" / "masks");
  for (int k = 0; k < 3; ++k) {
    auto s = scene(700 + k);
    cv::imwrite((root / "data" / "images" / (std::to_string(k) + ".png")).string(), s.image);
    cv::imwrite((root / "data" / "masks" / (std::to_string(k) + ".png")).string(), s.mask);
  }
  rc = std::system((tool + " --quiet --folds 2 --c 1 --hard-rounds 1 --hard-max 50 --data " +
                    (root / "data").string() + " --out " + (root / "m.yml").string() +
                    " --report " + (root / "r.txt").string() + " > /dev/null")
                       .c_str());
  ASSERT_EQ(rc, 0);
  auto m = sf::loadSvmModel((root / "m.yml").string());
  EXPECT_NE(m.provenance.find("--data"), std::string::npos);
  std::ifstream rf((root / "r.txt").string());
  const std::string rep((std::istreambuf_iterator<char>(rf)), {});
  EXPECT_NE(rep.find("confusion matrix"), std::string::npos);
  EXPECT_NE(rep.find("chosen: C=1"), std::string::npos);
  EXPECT_NE(rep.find("mixed (not used"), std::string::npos);
  EXPECT_NE(rep.find("hard-sample mining round 1"), std::string::npos) << rep;
}
