/* The despecular pipeline: one of the highlight removers, the optional fill of clipped cores,
 * and the highlight mask (for an alpha channel). Plain C++; the element is glue around this. */
#pragma once

#include "specular/core_inpaint.h"
#include "specular/intensity_ratio.h"
#include "specular/miyazaki.h"
#include "specular/shen_cai.h"

#include <opencv2/core.hpp>

namespace sf {
namespace specular {

enum class Method { ShenCai, Miyazaki, IntensityRatio };
const char *methodName(Method m);

struct FrameReport {
  double highlight_fraction = 0; /* pixels with >= mask_threshold levels removed, or filled */
  int core_pixels = 0;           /* clipped core pixels found (inpaint on) */
};

class Despecular {
public:
  struct Params {
    Method method = Method::IntensityRatio;
    bool inpaint = false;
    int mask_threshold = 8; /* levels removed for a pixel to count as highlight in the mask */
  };
  void setParams(const Params &p);
  const Params &params() const { return params_; }

  ShenCai &shenCai() { return shen_cai_; }
  Miyazaki &miyazaki() { return miyazaki_; }
  IntensityRatio &intensityRatio() { return ratio_; }
  CoreInpaint &inpainter() { return inpaint_; }

  /* Forget every method's image-wide statistics (new stream). */
  void reset();

  /* Processes @frame (8-bit, 3 or 4 channels) in place. If @alpha_channel >= 0 that byte of
   * each pixel receives the highlight mask (255 highlight or filled core, 0 elsewhere). */
  FrameReport process(cv::Mat &frame, int alpha_channel = -1);
  const cv::Mat &mask() const { return mask_; } /* of the last process() call */
  /* Unclipped float output (CV_32FC3 in [0,1]) without inpainting, for accuracy benchmarks. */
  void processFloat(const cv::Mat &in, cv::Mat &out);

private:
  void run(const cv::Mat &in, cv::Mat &out, cv::Mat *removed);
  Params params_;
  Method last_method_ = Method::IntensityRatio;
  bool started_ = false;
  ShenCai shen_cai_;
  Miyazaki miyazaki_;
  IntensityRatio ratio_;
  CoreInpaint inpaint_;
  cv::Mat removed_, mask_;
};

} // namespace specular
} // namespace sf
