// sf-svm-train: trains the svmdetect patch classifier from labelled images and writes the model
// file and a report. Shares src/svm/ with the element.
//
//   sf-svm-train --data DIR [--data DIR2 ...] --out model.yml [--report report.txt]
//   sf-svm-train --tube-scenes 40 --out model.yml        (the built-in test scenes)
//
// See docs/svmdetect.md for the data layout and every option.
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <unistd.h>
#include <vector>

#include "svm/svm_training.h"
#ifdef SF_HAVE_SYNTH
#include "svm/synth_scenes.h"
#endif
#include "svm/tube_scene.h"

namespace {

void usage(FILE *f) {
  std::fprintf(
      f,
      "usage: sf-svm-train (--data DIR ... | --tube-scenes N | --synth N) --out MODEL.yml "
      "[options]\n"
      "\n"
      "Training data (any combination):\n"
      "  --data DIR            image + mask PNG pairs: DIR/images/X.png (or DIR/frames/X.png,\n"
      "                        as sf-synth-export writes) + DIR/masks/X.png, or DIR/X.png +\n"
      "                        DIR/X_mask.png (mask: arm = white)\n"
      "  --tube-scenes N       N scenes of the built-in tube test renderer (src/svm/tube_scene)\n"
      "  --tube-size WxH       size of those scenes (default 960x540)\n"
      "  --tube-seed S         first seed of those scenes (default 1000)\n"
#ifdef SF_HAVE_SYNTH
      "  --synth N             N randomised scenes of the project's renderer (src/synth)\n"
      "  --synth-size WxH      their size (default 1920x1080)\n"
      "  --synth-seed S        first seed (default 1000)\n"
#endif
      "Features and sampling:\n"
      "  --patch-size P        patch side in px (default 25)\n"
      "  --sample-step S       features use every S-th pixel (default 3)\n"
      "  --candidates N        random patch positions per image (default 400)\n"
      "  --max-per-class N     balanced samples per class, at most (default 2500)\n"
      "  --arm-min F           arm sample if >= F of the patch is arm (default 0.6)\n"
      "  --bg-max F            background sample if <= F is arm (default 0.4);\n"
      "                        patches in between are mixed and not used\n"
      "SVM (cv::ml::SVM, C-SVC) and cross-validation:\n"
      "  --hard-rounds N       rounds of hard-sample mining (default 0): classify every\n"
      "                        image's full patch grid with the model, add the background\n"
      "                        patches it calls arm and the arm patches it misses, retrain\n"
      "  --hard-max N          hard samples added per round and class, at most (default 1500)\n"
      "  --hard-margin M       decision values within M of the wrong side count as hard\n"
      "                        (default 0.5; 0 = only misclassified patches)\n"
      "  --kernel K            poly (default), linear, rbf\n"
      "  --degree D            polynomial degree (default 3)\n"
      "  --coef0 C0            polynomial coef0 (default 1)\n"
      "  --c LIST              comma-separated C grid (default 0.1,1,10)\n"
      "  --gamma LIST          gamma grid (default 0.5,1,2 divided by the feature count)\n"
      "  --folds K             k-fold cross-validation (default 5)\n"
      "  --seed S              random seed (default 1)\n"
      "Output:\n"
      "  --out FILE            model file (required)\n"
      "  --report FILE         also write the report there\n"
      "  --quiet               no progress bar\n");
}

std::vector<double> parseList(const char *s) {
  std::vector<double> v;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ','))
    v.push_back(std::stod(item));
  if (v.empty())
    throw std::runtime_error(std::string("empty list: ") + s);
  return v;
}

void progressBar(int done, int total, const std::string &what) {
  const int width = 30;
  const int fill = total ? width * done / total : width;
  std::fprintf(stderr, "\r[%.*s%*s] %3d%% %-48.48s", fill, "##############################",
               width - fill, "", total ? 100 * done / total : 100, what.c_str());
  if (done >= total)
    std::fputc('\n', stderr);
  std::fflush(stderr);
}

} // namespace

int main(int argc, char **argv) {
  std::vector<std::string> dirs;
  int tube_scenes = 0, tube_w = 960, tube_h = 540;
  int synth_scenes = 0;
#ifdef SF_HAVE_SYNTH
  int synth_w = 1920, synth_h = 1080;
  unsigned synth_seed = 1000;
#endif
  unsigned tube_seed = 1000;
  std::string out, report_path;
  bool quiet = false;
  sf::PatchFeatureConfig feat;
  sf::PatchSampling sampling;
  sf::SvmTrainingConfig tc;
  sf::HardSampleMining mining;
  try {
    for (int i = 1; i < argc; ++i) {
      const std::string a = argv[i];
      auto next = [&]() -> const char * {
        if (i + 1 >= argc)
          throw std::runtime_error("option " + a + " needs a value");
        return argv[++i];
      };
      if (a == "--data")
        dirs.push_back(next());
      else if (a == "--tube-scenes")
        tube_scenes = std::atoi(next());
      else if (a == "--tube-size") {
        if (std::sscanf(next(), "%dx%d", &tube_w, &tube_h) != 2 || tube_w < 64 || tube_h < 64)
          throw std::runtime_error("--tube-size needs WxH, at least 64x64");
      } else if (a == "--tube-seed")
        tube_seed = unsigned(std::atol(next()));
#ifdef SF_HAVE_SYNTH
      else if (a == "--synth")
        synth_scenes = std::atoi(next());
      else if (a == "--synth-size") {
        if (std::sscanf(next(), "%dx%d", &synth_w, &synth_h) != 2 || synth_w < 64 || synth_h < 64)
          throw std::runtime_error("--synth-size needs WxH, at least 64x64");
      } else if (a == "--synth-seed")
        synth_seed = unsigned(std::atol(next()));
#endif
      else if (a == "--patch-size")
        feat.patch_size = std::atoi(next());
      else if (a == "--sample-step")
        feat.sample_step = std::atoi(next());
      else if (a == "--candidates")
        sampling.candidates_per_image = std::atoi(next());
      else if (a == "--max-per-class")
        sampling.max_per_class = std::atoi(next());
      else if (a == "--arm-min")
        sampling.arm_min_fraction = std::atof(next());
      else if (a == "--bg-max")
        sampling.bg_max_fraction = std::atof(next());
      else if (a == "--hard-rounds")
        mining.rounds = std::atoi(next());
      else if (a == "--hard-max")
        mining.max_per_class = std::atoi(next());
      else if (a == "--hard-margin")
        mining.margin = std::atof(next());
      else if (a == "--kernel") {
        const std::string k = next();
        if (k == "poly")
          tc.kernel = cv::ml::SVM::POLY;
        else if (k == "linear")
          tc.kernel = cv::ml::SVM::LINEAR;
        else if (k == "rbf")
          tc.kernel = cv::ml::SVM::RBF;
        else
          throw std::runtime_error("unknown kernel '" + k + "' (poly, linear, rbf)");
      } else if (a == "--degree")
        tc.degree = std::atof(next());
      else if (a == "--coef0")
        tc.coef0 = std::atof(next());
      else if (a == "--c")
        tc.c_grid = parseList(next());
      else if (a == "--gamma")
        tc.gamma_grid = parseList(next());
      else if (a == "--folds")
        tc.folds = std::atoi(next());
      else if (a == "--seed")
        tc.seed = sampling.seed = unsigned(std::atol(next()));
      else if (a == "--out")
        out = next();
      else if (a == "--report")
        report_path = next();
      else if (a == "--quiet")
        quiet = true;
      else if (a == "--help" || a == "-h") {
        usage(stdout);
        return 0;
      } else
        throw std::runtime_error("unknown option " + a);
    }
    if (out.empty() || (dirs.empty() && tube_scenes <= 0 && synth_scenes <= 0)) {
      usage(stderr);
      return 2;
    }
    if (sampling.arm_min_fraction <= sampling.bg_max_fraction || sampling.arm_min_fraction > 1 ||
        sampling.bg_max_fraction < 0)
      throw std::runtime_error("need 0 <= --bg-max < --arm-min <= 1");
    feat.validate();

    std::vector<sf::LabelledImage> images;
    for (const auto &d : dirs) {
      auto v = sf::loadImageMaskFolder(d);
      images.insert(images.end(), v.begin(), v.end());
    }
    for (int k = 0; k < tube_scenes; ++k) {
      sf::TubeSceneParams p;
      p.width = tube_w;
      p.height = tube_h;
      p.seed = tube_seed + unsigned(k);
      p.style = int(p.seed % 5); // styles 0..4; 5 is kept for testing
      p.arm = k % 10 != 9;       // every tenth scene without arm: pure background
      sf::TubeScene s = sf::renderTubeScene(p);
      images.push_back({"tube-" + std::to_string(p.seed), s.image, s.mask});
      if (!quiet)
        progressBar(k + 1, tube_scenes, "rendering tube scenes");
    }
#ifdef SF_HAVE_SYNTH
    for (int k = 0; k < synth_scenes; ++k) {
      sf::TubeScene s = sf::renderSynthScene(synth_seed + unsigned(k), synth_w, synth_h,
                                             sf::SynthVariation::kTraining);
      images.push_back({"synth-" + std::to_string(synth_seed + k), s.image, s.mask});
      if (!quiet)
        progressBar(k + 1, synth_scenes, "rendering synthetic scenes");
    }
#endif
    const sf::ProgressFn prog = quiet ? sf::ProgressFn() : sf::ProgressFn(progressBar);
    sf::PatchSamples samples = sf::samplePatches(images, feat, sampling, prog);
    sf::TrainingReport rep;
    sf::SvmModel model = sf::trainSvmModel(samples, feat, tc, &rep, prog);
    std::ostringstream mined;
    for (int round = 0; round < mining.rounds; ++round) {
      const sf::MiningReport mr =
          sf::mineHardSamples(images, model, sampling, mining, samples, prog);
      mined << "hard-sample mining round " << round + 1 << " (model of " << rep.samples
            << " samples, CV accuracy " << rep.best.cv.accuracy() << ", " << rep.seconds
            << " s): " << mr.hard_background << " background and " << mr.hard_arm
            << " arm patches of the full grids within the margin " << mining.margin << "; added "
            << mr.added_background << " + " << mr.added_arm << "\n";
      model = sf::trainSvmModel(samples, feat, tc, &rep, prog);
    }
    std::ostringstream cmd;
    for (int i = 0; i < argc; ++i)
      cmd << (i ? " " : "") << (i ? argv[i] : "sf-svm-train");
    model.provenance = cmd.str();
    sf::saveSvmModel(model, out);

    std::ostringstream txt;
    txt << "sf-svm-train report\n";
    txt << "command: " << model.provenance << "\n";
    txt << "images: " << images.size() << "\n";
    txt << "patch candidates: " << samples.arm_candidates << " arm, " << samples.bg_candidates
        << " background, " << samples.mixed_discarded << " mixed (not used; arm fraction between "
        << sampling.bg_max_fraction << " and " << sampling.arm_min_fraction << ")\n";
    txt << mined.str();
    txt << "model: " << model.describe() << "\n";
    txt << rep.text();
    std::cout << txt.str();
    if (!report_path.empty()) {
      std::ofstream r(report_path);
      if (!(r << txt.str()))
        throw std::runtime_error(report_path + ": cannot write the report");
    }
  } catch (const std::exception &e) {
    std::fprintf(stderr, "\nsf-svm-train: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
