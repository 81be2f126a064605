#include "specular/white_objects.h"

#include "specular/pixel_access.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>

namespace sf {
namespace specular {

namespace {
constexpr int kGrid = 8;
}

int WhiteObjectGuard::protect(const cv::Mat &in) {
  const int step = colourPixelStep(in);
  n_ = 0;
  const int gw = (in.cols + kGrid - 1) / kGrid, gh = (in.rows + kGrid - 1) / kGrid;
  grid_.create(gh, gw, CV_8UC1);
  for (int gy = 0; gy < gh; ++gy) {
    const uint8_t *row = in.ptr<uint8_t>(std::min(in.rows - 1, gy * kGrid + kGrid / 2));
    uint8_t *g = grid_.ptr<uint8_t>(gy);
    for (int gx = 0; gx < gw; ++gx) {
      const uint8_t *p = row + std::min(in.cols - 1, gx * kGrid + kGrid / 2) * step;
      const int m = std::min({p[0], p[1], p[2]}), M = std::max({p[0], p[1], p[2]});
      g[gx] = (m >= params_.min_level && (M - m) <= params_.max_saturation * M) ? 1 : 0;
    }
  }
  const int n = cv::connectedComponentsWithStats(grid_, labels_, stats_, centroids_, 8, CV_32S);
  const double min_area = params_.min_area * (double)gw * gh;
  keep_.create(grid_.size(), CV_8UC1);
  keep_.setTo(0);
  bool any = false;
  for (int i = 1; i < n; ++i)
    if (stats_.at<int>(i, cv::CC_STAT_AREA) >= std::max(4.0, min_area)) {
      keep_.setTo(255, labels_ == i);
      any = true;
    }
  if (!any) {
    full_.release();
    return 0;
  }
  /* One grid step of margin covers the object's anti-aliased border. */
  cv::dilate(keep_, keep_, cv::Mat());
  cv::resize(keep_, full_, cv::Size(gw * kGrid, gh * kGrid), 0, 0, cv::INTER_NEAREST);
  full_ = full_(cv::Rect(0, 0, in.cols, in.rows)).clone();
  in.copyTo(saved_, full_);
  n_ = cv::countNonZero(full_);
  return n_;
}

void WhiteObjectGuard::restore(cv::Mat &frame, cv::Mat *removed) const {
  if (n_ == 0 || full_.size() != frame.size())
    return;
  saved_.copyTo(frame, full_);
  if (removed && removed->size() == frame.size())
    removed->setTo(0, full_);
}

} // namespace specular
} // namespace sf
