#include "specular/despecular.h"

#include "specular/pixel_access.h"
#include "specular/row_kernels.h"

#include <algorithm>

namespace sf {
namespace specular {

const char *methodName(Method m) {
  switch (m) {
  case Method::ShenCai:
    return "shen-cai";
  case Method::Miyazaki:
    return "miyazaki";
  case Method::IntensityRatio:
    return "intensity-ratio";
  }
  return "?";
}

void Despecular::setParams(const Params &p) {
  params_ = p;
}

void Despecular::reset() {
  shen_cai_.reset();
  ratio_.reset();
  started_ = false;
}

void Despecular::run(const cv::Mat &in, cv::Mat &out, cv::Mat *removed) {
  /* A method that was not in use on the previous frame has stale statistics: start afresh
   * (exact statistics of this frame), so a switch takes effect on the very next frame. */
  if (!started_ || params_.method != last_method_) {
    shen_cai_.reset();
    ratio_.reset();
  }
  started_ = true;
  last_method_ = params_.method;
  switch (params_.method) {
  case Method::ShenCai:
    shen_cai_.apply(in, out, removed);
    break;
  case Method::Miyazaki:
    miyazaki_.apply(in, out, removed);
    break;
  case Method::IntensityRatio:
    ratio_.apply(in, out, removed);
    break;
  }
}

FrameReport Despecular::process(cv::Mat &frame, int alpha_channel) {
  colourPixelStep(frame);
  FrameReport rep;
  if (frame.empty())
    return rep;
  if (params_.inpaint)
    rep.core_pixels = inpaint_.findCores(frame);
  const bool want_mask = alpha_channel >= 0;
  if (params_.protect_white)
    rep.protected_pixels = guard_.protect(frame);
  run(frame, frame, &removed_);
  if (params_.inpaint && rep.core_pixels > 0)
    inpaint_.fill(frame, &removed_, std::clamp(params_.mask_threshold, 1, 255));
  if (rep.protected_pixels > 0)
    guard_.restore(frame, &removed_);
  const bool filled = params_.inpaint && rep.core_pixels > 0 && !inpaint_.holes().empty();
  /* Mask: removed >= threshold, or filled core, but not protected; counted (one pass over the
   * frame; the corrections only touch the cores' and the white objects' boxes). */
  const int thr = std::clamp(params_.mask_threshold, 1, 255);
  const RowKernels &K = rowKernels();
  mask_.create(frame.size(), CV_8UC1);
  int64_t n = 0;
  for (int y = 0; y < frame.rows; ++y)
    n += K.mask(removed_.ptr<uint8_t>(y), thr, mask_.ptr<uint8_t>(y), frame.cols);
  if (filled) {
    const int g = std::max(0, inpaint_.params().margin);
    const cv::Rect c = inpaint_.roi();
    const cv::Rect r = cv::Rect(c.x - g, c.y - g, c.width + 2 * g, c.height + 2 * g) &
                       cv::Rect(0, 0, frame.cols, frame.rows);
    cv::Mat m = mask_(r);
    n -= cv::countNonZero(m);
    cv::bitwise_or(m, inpaint_.holes()(r), m);
    n += cv::countNonZero(m);
  }
  if (rep.protected_pixels > 0)
    n -= guard_.clear(mask_);
  if (want_mask && alpha_channel == 3 && frame.channels() == 4) {
    const RowKernels &K = rowKernels();
    for (int y = 0; y < frame.rows; ++y)
      K.alpha(frame.ptr<uint8_t>(y), mask_.ptr<uint8_t>(y), frame.cols);
  } else if (want_mask) {
    const int from_to[] = {0, alpha_channel};
    cv::mixChannels(&mask_, 1, &frame, 1, from_to, 1);
  }
  rep.highlight_fraction = (double)n / (double)frame.total();
  return rep;
}

void Despecular::processFloat(const cv::Mat &in, cv::Mat &out) {
  out.create(in.size(), CV_32FC3);
  run(in, out, nullptr);
}

} // namespace specular
} // namespace sf
