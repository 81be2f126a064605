#include "svm/patch_classifier.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>
#include <stdexcept>

namespace sf {

namespace {

constexpr int kBlock = 64; // patches evaluated together (the vectorised dimension)

// Evaluates the packed polynomial for kBlock patches (features transposed: x[k * kBlock + b]).
// Two versions: AVX2+FMA (picked at run time when the CPU has it, so the build needs no -march
// flag) and a portable one for other CPUs.
typedef float v8f __attribute__((vector_size(32)));

#if defined(__x86_64__) && defined(__GNUC__)
#define SF_HAVE_AVX2_PATH 1
__attribute__((target("avx2,fma"))) void evalPackedAvx2(const float *coef, float k0, int d,
                                                        const float *x, float *out) {
  // Four independent groups of 8 patches (named variables so they stay in registers) hide the
  // latency of the multiply-add chains. A macro, not a function: returning an AVX vector by
  // value would change the ABI.
#define SF_LOAD8(v, k, l) std::memcpy(&(v), x + (k)*kBlock + g + 8 * (l), sizeof(v))
  for (int g = 0; g < kBlock; g += 32) {
    v8f a0 = v8f{} + k0, a1 = a0, a2 = a0, a3 = a0;
    const float *c = coef;
    for (int i = 0; i < d; ++i) {
      v8f xi0, xi1, xi2, xi3;
      SF_LOAD8(xi0, i, 0), SF_LOAD8(xi1, i, 1), SF_LOAD8(xi2, i, 2), SF_LOAD8(xi3, i, 3);
      const float w1 = *c++;
      a0 += xi0 * w1, a1 += xi1 * w1, a2 += xi2 * w1, a3 += xi3 * w1;
      for (int j = i; j < d; ++j) {
        const float w2 = *c++;
        v8f q0 = v8f{} + w2, q1 = q0, q2 = q0, q3 = q0;
        for (int k = j; k < d; ++k) {
          const float w3 = *c++;
          v8f x0, x1, x2, x3;
          SF_LOAD8(x0, k, 0), SF_LOAD8(x1, k, 1), SF_LOAD8(x2, k, 2), SF_LOAD8(x3, k, 3);
          q0 += x0 * w3, q1 += x1 * w3, q2 += x2 * w3, q3 += x3 * w3;
        }
        v8f x0, x1, x2, x3;
        SF_LOAD8(x0, j, 0), SF_LOAD8(x1, j, 1), SF_LOAD8(x2, j, 2), SF_LOAD8(x3, j, 3);
        a0 += xi0 * x0 * q0, a1 += xi1 * x1 * q1, a2 += xi2 * x2 * q2, a3 += xi3 * x3 * q3;
      }
    }
    std::memcpy(out + g, &a0, sizeof a0), std::memcpy(out + g + 8, &a1, sizeof a1);
    std::memcpy(out + g + 16, &a2, sizeof a2), std::memcpy(out + g + 24, &a3, sizeof a3);
  }
#undef SF_LOAD8
}
#endif

// Portable version: the compiler vectorises the loops over the block with the baseline ISA.
void evalPackedPortable(const float *coef, float k0, int d, const float *x, float *out) {
  float acc[kBlock], q[kBlock];
  for (int b = 0; b < kBlock; ++b)
    acc[b] = k0;
  const float *c = coef;
  for (int i = 0; i < d; ++i) {
    const float *xi = x + i * kBlock;
    const float w1 = *c++;
    for (int b = 0; b < kBlock; ++b)
      acc[b] += w1 * xi[b];
    for (int j = i; j < d; ++j) {
      const float *xj = x + j * kBlock;
      const float w2 = *c++;
      for (int b = 0; b < kBlock; ++b)
        q[b] = w2;
      for (int k = j; k < d; ++k) {
        const float *xk = x + k * kBlock;
        const float w3 = *c++;
        for (int b = 0; b < kBlock; ++b)
          q[b] += w3 * xk[b];
      }
      for (int b = 0; b < kBlock; ++b)
        acc[b] += xi[b] * xj[b] * q[b];
    }
  }
  for (int b = 0; b < kBlock; ++b)
    out[b] = acc[b];
}

using EvalFn = void (*)(const float *, float, int, const float *, float *);
EvalFn pickEvaluator() {
#ifdef SF_HAVE_AVX2_PATH
  __builtin_cpu_init();
  if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma"))
    return evalPackedAvx2;
#endif
  return evalPackedPortable;
}
const EvalFn evalPacked = pickEvaluator();

} // namespace

PatchClassifier::PatchClassifier(const SvmModel &model) : model_(model) {
  if (!model_.svm || !model_.svm->isTrained())
    throw std::invalid_argument("PatchClassifier needs a trained model");
  // Which sign of OpenCV's raw decision value means "arm": read it off the model itself.
  const cv::Mat sv = model_.svm->getSupportVectors();
  cv::Mat raw, lab;
  model_.svm->predict(sv, raw, cv::ml::StatModel::RAW_OUTPUT);
  model_.svm->predict(sv, lab);
  int best = 0;
  for (int r = 1; r < raw.rows; ++r)
    if (std::abs(raw.at<float>(r)) > std::abs(raw.at<float>(best)))
      best = r;
  const bool arm = std::lround(lab.at<float>(best)) == kArmLabel;
  arm_sign_ = ((raw.at<float>(best) > 0) == arm) ? 1 : -1;
  const int kernel = model_.svm->getKernelType();
  const double deg = model_.svm->getDegree();
  if (kernel == cv::ml::SVM::LINEAR ||
      (kernel == cv::ml::SVM::POLY && deg >= 1 && deg <= 3 && deg == std::floor(deg))) {
    degree_ = kernel == cv::ml::SVM::LINEAR ? 1 : int(deg);
    collapse();
    collapsed_ = true;
    calibrateMargin();
  }
}

void PatchClassifier::collapse() {
  const int d = kPatchFeatureCount;
  const bool linear = model_.svm->getKernelType() == cv::ml::SVM::LINEAR;
  const double g = linear ? 1.0 : model_.svm->getGamma();
  const double c0 = linear ? 0.0 : model_.svm->getCoef0();
  cv::Mat alpha, svidx;
  const double rho = model_.svm->getDecisionFunction(0, alpha, svidx);
  alpha.convertTo(alpha, CV_64F);
  svidx.convertTo(svidx, CV_32S);
  const cv::Mat sv = model_.svm->getSupportVectors();

  // Expand sum_i a_i (g s_i.x + c0)^p binomially, in double, into monomials of x.
  double k0 = 0;
  std::vector<double> w1(d, 0.0), w2(d * d, 0.0), w3;
  if (degree_ == 3)
    w3.assign(size_t(d) * d * d, 0.0);
  std::vector<double> s(d);
  for (int n = 0; n < alpha.rows * alpha.cols; ++n) {
    const double a = alpha.at<double>(n);
    const float *row = sv.ptr<float>(svidx.at<int>(n));
    for (int k = 0; k < d; ++k)
      s[k] = row[k];
    if (degree_ == 1) {
      k0 += a * c0;
      for (int i = 0; i < d; ++i)
        w1[i] += a * g * s[i];
    } else if (degree_ == 2) {
      k0 += a * c0 * c0;
      for (int i = 0; i < d; ++i) {
        w1[i] += a * 2 * c0 * g * s[i];
        for (int j = i; j < d; ++j)
          w2[i * d + j] += a * g * g * s[i] * s[j] * (i == j ? 1 : 2);
      }
    } else {
      k0 += a * c0 * c0 * c0;
      for (int i = 0; i < d; ++i) {
        w1[i] += a * 3 * c0 * c0 * g * s[i];
        for (int j = i; j < d; ++j) {
          const double sij = s[i] * s[j];
          w2[i * d + j] += a * 3 * c0 * g * g * sij * (i == j ? 1 : 2);
          const double base = a * g * g * g * sij;
          for (int k = j; k < d; ++k) {
            // Multiplicity of the monomial x_i x_j x_k among the d^3 ordered products.
            const int m = (i == j && j == k) ? 1 : (i == j || j == k) ? 3 : 6;
            w3[(size_t(i) * d + j) * d + k] += base * s[k] * m;
          }
        }
      }
    }
  }
  k0 -= rho;
  const double sg = arm_sign_;
  k0_ = float(sg * k0);
  coef_.clear();
  for (int i = 0; i < d; ++i) {
    coef_.push_back(float(sg * w1[i]));
    for (int j = i; j < d; ++j) {
      coef_.push_back(float(sg * w2[i * d + j]));
      for (int k = j; k < d; ++k)
        coef_.push_back(degree_ == 3 ? float(sg * w3[(size_t(i) * d + j) * d + k]) : 0.0f);
    }
  }
}

void PatchClassifier::evaluateBlock(const float *x, int /*stride*/, int /*n*/, float *out) const {
  evalPacked(coef_.data(), k0_, kPatchFeatureCount, x, out);
}

void PatchClassifier::calibrateMargin() {
  // Float rounding of the collapsed sum vs OpenCV's own float kernel values: measure the largest
  // difference on the support vectors and on random feature vectors around them, and treat
  // anything within a safety factor of it as "too close to call" (re-evaluated by OpenCV).
  const cv::Mat sv = model_.svm->getSupportVectors();
  const int d = kPatchFeatureCount;
  std::mt19937 rng(12345);
  std::normal_distribution<float> nd(0.f, 1.f);
  const int extra = 2048;
  cv::Mat probe(sv.rows + extra, d, CV_32F);
  sv.copyTo(probe.rowRange(0, sv.rows));
  for (int r = 0; r < extra; ++r) {
    const float *base = sv.ptr<float>(r % sv.rows);
    float *p = probe.ptr<float>(sv.rows + r);
    for (int k = 0; k < d; ++k)
      p[k] = base[k] + 0.5f * nd(rng);
  }
  margin_ = 0;
  std::vector<float> mine;
  // Evaluate without the fallback (margin 0) and compare with OpenCV's raw decision values.
  cv::Mat blocks(d, kBlock, CV_32F);
  float out[kBlock];
  cv::Mat raw;
  model_.svm->predict(probe, raw, cv::ml::StatModel::RAW_OUTPUT);
  double maxdiff = 0, maxabs = 0;
  for (int r0 = 0; r0 < probe.rows; r0 += kBlock) {
    const int n = std::min(kBlock, probe.rows - r0);
    blocks.setTo(0);
    for (int b = 0; b < n; ++b)
      for (int k = 0; k < d; ++k)
        blocks.at<float>(k, b) = probe.at<float>(r0 + b, k);
    evaluateBlock(blocks.ptr<float>(), kBlock, n, out);
    for (int b = 0; b < n; ++b) {
      const double ref = arm_sign_ * double(raw.at<float>(r0 + b));
      maxdiff = std::max(maxdiff, std::abs(ref - out[b]));
      maxabs = std::max(maxabs, std::abs(ref));
    }
  }
  margin_ = float(std::max(16 * maxdiff, 1e-6 * (1 + maxabs)));
}

void PatchClassifier::scores(const cv::Mat &raw_features, std::vector<float> &out) {
  CV_Assert(raw_features.type() == CV_32F && raw_features.cols == kPatchFeatureCount);
  const int N = raw_features.rows, d = kPatchFeatureCount;
  out.resize(N);
  last_fallbacks_ = 0;
  if (N == 0)
    return;
  raw_features.copyTo(std_);
  model_.standardise(std_);
  if (!collapsed_) {
    cv::Mat raw;
    model_.svm->predict(std_, raw, cv::ml::StatModel::RAW_OUTPUT);
    for (int r = 0; r < N; ++r)
      out[r] = arm_sign_ * raw.at<float>(r);
    return;
  }
  const int nblocks = (N + kBlock - 1) / kBlock;
  soa_.create(nblocks * d, kBlock, CV_32F);
  for (int bi = 0; bi < nblocks; ++bi) {
    float *blk = soa_.ptr<float>(bi * d);
    const int r0 = bi * kBlock, n = std::min(kBlock, N - r0);
    for (int b = 0; b < n; ++b) {
      const float *row = std_.ptr<float>(r0 + b);
      for (int k = 0; k < d; ++k)
        blk[k * kBlock + b] = row[k];
    }
    for (int b = n; b < kBlock; ++b)
      for (int k = 0; k < d; ++k)
        blk[k * kBlock + b] = 0.f;
    float res[kBlock];
    evaluateBlock(blk, kBlock, n, res);
    for (int b = 0; b < n; ++b)
      out[r0 + b] = res[b];
  }
  for (int r = 0; r < N; ++r) {
    if (std::abs(out[r]) >= margin_)
      continue;
    // Too close to the boundary to trust float rounding: ask OpenCV for the exact decision.
    const float lab = model_.svm->predict(std_.row(r));
    const float mag = std::max(std::abs(out[r]), 1e-12f);
    out[r] = std::lround(lab) == kArmLabel ? mag : -mag;
    ++last_fallbacks_;
  }
}

void PatchClassifier::scoresOpenCV(const cv::Mat &raw_features, std::vector<float> &out) {
  CV_Assert(raw_features.type() == CV_32F && raw_features.cols == kPatchFeatureCount);
  const int N = raw_features.rows;
  out.resize(N);
  if (N == 0)
    return;
  raw_features.copyTo(std_);
  model_.standardise(std_);
  cv::Mat raw;
  model_.svm->predict(std_, raw, cv::ml::StatModel::RAW_OUTPUT);
  for (int r = 0; r < N; ++r)
    out[r] = arm_sign_ * raw.at<float>(r);
}

} // namespace sf
