#include "sf-element-util.h"

#include <stdexcept>

namespace sf {

int cvTypeForFormat(GstVideoFormat format) {
  switch (format) {
  case GST_VIDEO_FORMAT_RGB:
  case GST_VIDEO_FORMAT_BGR:
    return CV_8UC3;
  case GST_VIDEO_FORMAT_RGBx:
  case GST_VIDEO_FORMAT_BGRx:
  case GST_VIDEO_FORMAT_xRGB:
  case GST_VIDEO_FORMAT_xBGR:
  case GST_VIDEO_FORMAT_RGBA:
  case GST_VIDEO_FORMAT_BGRA:
  case GST_VIDEO_FORMAT_ARGB:
  case GST_VIDEO_FORMAT_ABGR:
    return CV_8UC4;
  case GST_VIDEO_FORMAT_UYVY:
  case GST_VIDEO_FORMAT_YUY2:
    return CV_8UC2;
  case GST_VIDEO_FORMAT_GRAY8:
  case GST_VIDEO_FORMAT_I420:
  case GST_VIDEO_FORMAT_NV12:
    return CV_8UC1;
  default:
    return -1;
  }
}

cv::Mat planeMat(GstVideoFrame *frame, guint plane, int cv_type) {
  const int w = GST_VIDEO_FRAME_COMP_WIDTH(frame, plane);
  const int h = GST_VIDEO_FRAME_COMP_HEIGHT(frame, plane);
  int width = w;
  /* Packed 4:2:2 stores two pixels in 4 bytes: one CV_8UC2 element per pixel. */
  if (plane == 0)
    width = GST_VIDEO_FRAME_WIDTH(frame);
  else if (GST_VIDEO_FRAME_FORMAT(frame) == GST_VIDEO_FORMAT_NV12)
    cv_type = CV_8UC2; /* interleaved UV */
  return cv::Mat(plane == 0 ? GST_VIDEO_FRAME_HEIGHT(frame) : h, width, cv_type,
                 GST_VIDEO_FRAME_PLANE_DATA(frame, plane),
                 GST_VIDEO_FRAME_PLANE_STRIDE(frame, plane));
}

cv::Mat frameMat(GstVideoFrame *frame) {
  const int type = cvTypeForFormat(GST_VIDEO_FRAME_FORMAT(frame));
  if (type < 0)
    return cv::Mat();
  return planeMat(frame, 0, type);
}

void toMeta(const CameraModel &cam, GstSfCameraModel *out) {
  out->valid = cam.valid;
  out->width = cam.width;
  out->height = cam.height;
  out->fx = cam.fx;
  out->fy = cam.fy;
  out->cx = cam.cx;
  out->cy = cam.cy;
  for (int i = 0; i < 5; ++i)
    out->dist[i] = cam.dist[i];
}

CameraModel fromMeta(const GstSfCameraModel &in) {
  CameraModel c;
  c.valid = in.valid;
  c.width = in.width;
  c.height = in.height;
  c.fx = in.fx;
  c.fy = in.fy;
  c.cx = in.cx;
  c.cy = in.cy;
  for (int i = 0; i < 5; ++i)
    c.dist[i] = in.dist[i];
  return c;
}

gboolean loadCalibrationForCaps(const gchar *path, const GstVideoInfo *info, CameraModel *cam,
                                std::string *err_msg) {
  try {
    *cam = loadCameraModel(path);
  } catch (const std::exception &e) {
    *err_msg = e.what();
    return FALSE;
  }
  if (cam->width > 0 && cam->height > 0 &&
      (cam->width != GST_VIDEO_INFO_WIDTH(info) || cam->height != GST_VIDEO_INFO_HEIGHT(info))) {
    *err_msg = std::string(path) + ": calibrated for " + std::to_string(cam->width) + "x" +
               std::to_string(cam->height) + " but the stream is " +
               std::to_string(GST_VIDEO_INFO_WIDTH(info)) + "x" +
               std::to_string(GST_VIDEO_INFO_HEIGHT(info)) +
               " (calibrate at this size, or scale the stream to the calibrated size)";
    return FALSE;
  }
  if (cam->width == 0 || cam->height == 0) {
    cam->width = GST_VIDEO_INFO_WIDTH(info);
    cam->height = GST_VIDEO_INFO_HEIGHT(info);
  }
  return TRUE;
}

GstClockTime bufferRunningTime(GstBaseTransform *trans, GstBuffer *buf) {
  if (!GST_BUFFER_PTS_IS_VALID(buf) || trans->segment.format != GST_FORMAT_TIME)
    return GST_CLOCK_TIME_NONE;
  return gst_segment_to_running_time(&trans->segment, GST_FORMAT_TIME, GST_BUFFER_PTS(buf));
}

} // namespace sf
