/* Helpers shared by the stiffflop elements: frame <-> cv::Mat views, camera model conversion,
 * running time of a buffer. Kept tiny: everything with maths in it lives in src/. */
#pragma once

#include <gst/gst.h>
#include <gst/base/gstbasetransform.h>
#include <gst/video/video.h>
#include <gst/stiffflop/stiffflop.h>

#include <opencv2/core.hpp>

#include "common/camera_model.h"

namespace sf {

/* OpenCV element type of a packed format's plane 0 (CV_8UC3 for RGB/BGR, CV_8UC4 for the
 * x/A variants, CV_8UC2 for UYVY/YUY2, CV_8UC1 for GRAY8 and planar Y); -1 if unsupported. */
int cvTypeForFormat(GstVideoFormat format);

/* A zero-copy view of plane @plane of a mapped frame, honouring its stride. */
cv::Mat planeMat(GstVideoFrame *frame, guint plane, int cv_type);
/* Plane 0 of a packed frame (type from cvTypeForFormat). Empty Mat if unsupported. */
cv::Mat frameMat(GstVideoFrame *frame);

/* Conversion between the public C struct and the algorithm library's camera. */
void toMeta(const CameraModel &cam, GstSfCameraModel *out);
CameraModel fromMeta(const GstSfCameraModel &in);

/* Loads a calibration file and checks its image size against the caps.
 * Returns FALSE and fills @err_msg (for GST_ELEMENT_ERROR) on failure. */
gboolean loadCalibrationForCaps(const gchar *path, const GstVideoInfo *info, CameraModel *cam,
                                std::string *err_msg);

/* Running time of @buf's PTS in @trans's segment (GST_CLOCK_TIME_NONE if unknown). */
GstClockTime bufferRunningTime(GstBaseTransform *trans, GstBuffer *buf);

} // namespace sf
