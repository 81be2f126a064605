#include "specular/despecular.h"

#include "specular/pixel_access.h"

#include <algorithm>

namespace sf {
namespace specular {

const char *methodName (Method m)
{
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

void Despecular::setParams (const Params &p)
{
  params_ = p;
}

void Despecular::reset ()
{
  shen_cai_.reset ();
  ratio_.reset ();
  started_ = false;
}

void Despecular::run (const cv::Mat &in, cv::Mat &out, cv::Mat *removed)
{
  /* A method that was not in use on the previous frame has stale statistics: start afresh
   * (exact statistics of this frame), so a switch takes effect on the very next frame. */
  if (!started_ || params_.method != last_method_) {
    shen_cai_.reset ();
    ratio_.reset ();
  }
  started_ = true;
  last_method_ = params_.method;
  switch (params_.method) {
    case Method::ShenCai:
      shen_cai_.apply (in, out, removed);
      break;
    case Method::Miyazaki:
      miyazaki_.apply (in, out, removed);
      break;
    case Method::IntensityRatio:
      ratio_.apply (in, out, removed);
      break;
  }
}

FrameReport Despecular::process (cv::Mat &frame, int alpha_channel)
{
  colourPixelStep (frame);
  FrameReport rep;
  if (frame.empty ())
    return rep;
  if (params_.inpaint)
    rep.core_pixels = inpaint_.findCores (frame);
  const bool want_mask = alpha_channel >= 0;
  run (frame, frame, &removed_);
  if (params_.inpaint && rep.core_pixels > 0)
    inpaint_.fill (frame, nullptr);
  const bool filled = params_.inpaint && rep.core_pixels > 0 && !inpaint_.holes ().empty ();
  /* Mask: count (and write to alpha) in one pass over the removed-amount map. */
  const int step = frame.channels ();
  const uint8_t thr = (uint8_t) std::clamp (params_.mask_threshold, 1, 255);
  int64_t n = 0;
  for (int y = 0; y < frame.rows; ++y) {
    const uint8_t *r = removed_.ptr<uint8_t> (y);
    const uint8_t *h = filled ? inpaint_.holes ().ptr<uint8_t> (y) : nullptr;
    uint8_t *a = want_mask ? frame.ptr<uint8_t> (y) + alpha_channel : nullptr;
    int rn = 0;
    for (int x = 0; x < frame.cols; ++x) {
      const bool hl = r[x] >= thr || (h && h[x]);
      rn += hl;
      if (a) {
        *a = hl ? 255 : 0;
        a += step;
      }
    }
    n += rn;
  }
  rep.highlight_fraction = (double) n / (double) frame.total ();
  return rep;
}

void Despecular::processFloat (const cv::Mat &in, cv::Mat &out)
{
  out.create (in.size (), CV_32FC3);
  run (in, out, nullptr);
}

}  // namespace specular
}  // namespace sf
