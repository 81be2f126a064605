// Zero-copy cv::Mat views of GstVideoFrames honour the stride (odd widths such as 321 px).
#include <gtest/gtest.h>

#include <gst/gst.h>
#include <gst/video/video.h>

#include "sf-element-util.h"

namespace {

struct GstInit {
  GstInit() { gst_init(nullptr, nullptr); }
} gst_init_once;

void checkFormat(GstVideoFormat fmt, int width, int height, int channels) {
  GstVideoInfo info;
  gst_video_info_set_format(&info, fmt, width, height);
  GstBuffer *buf = gst_buffer_new_allocate(nullptr, GST_VIDEO_INFO_SIZE(&info), nullptr);
  GstVideoFrame frame;
  ASSERT_TRUE(gst_video_frame_map(&frame, &info, buf, GST_MAP_READWRITE));
  const int stride = GST_VIDEO_FRAME_PLANE_STRIDE(&frame, 0);
  guint8 *data = (guint8 *)GST_VIDEO_FRAME_PLANE_DATA(&frame, 0);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < stride; ++x)
      data[y * stride + x] = (guint8)((x * 7 + y * 13) & 0xff);
  cv::Mat m = sf::frameMat(&frame);
  ASSERT_FALSE(m.empty());
  EXPECT_EQ(m.cols, width);
  EXPECT_EQ(m.rows, height);
  EXPECT_EQ((int)m.step[0], stride);
  EXPECT_EQ(m.data, data); // a view, not a copy
  EXPECT_EQ(m.channels(), channels);
  // Every pixel of the view is the frame's pixel at the same (x, y).
  for (int y = 0; y < height; y += 7)
    for (int x = 0; x < width; x += 5)
      for (int c = 0; c < channels; ++c)
        ASSERT_EQ(m.ptr<guint8>(y)[x * channels + c], data[y * stride + x * channels + c])
            << "x=" << x << " y=" << y;
  gst_video_frame_unmap(&frame);
  gst_buffer_unref(buf);
}

} // namespace

TEST(FrameMapping, OddWidthRgbHasPaddedStride) {
  GstVideoInfo info;
  gst_video_info_set_format(&info, GST_VIDEO_FORMAT_RGB, 321, 11);
  EXPECT_EQ(GST_VIDEO_INFO_PLANE_STRIDE(&info, 0), 964); // 4-byte aligned, not 963
  checkFormat(GST_VIDEO_FORMAT_RGB, 321, 11, 3);
}

TEST(FrameMapping, PackedFormats) {
  checkFormat(GST_VIDEO_FORMAT_BGR, 321, 9, 3);
  checkFormat(GST_VIDEO_FORMAT_BGRx, 321, 9, 4);
  checkFormat(GST_VIDEO_FORMAT_GRAY8, 321, 9, 1);
  checkFormat(GST_VIDEO_FORMAT_UYVY, 322, 9, 2);
}

TEST(FrameMapping, UnsupportedFormatGivesEmptyMat) {
  EXPECT_EQ(sf::cvTypeForFormat(GST_VIDEO_FORMAT_v210), -1);
}

TEST(FrameMapping, CameraRoundTripThroughMetaStruct) {
  sf::CameraModel c = sf::CameraModel::fromFov(1920, 1080, 75);
  c.dist = {0.1, -0.2, 0.001, 0.002, 0.03};
  GstSfCameraModel m;
  sf::toMeta(c, &m);
  sf::CameraModel b = sf::fromMeta(m);
  EXPECT_EQ(b.width, 1920);
  EXPECT_DOUBLE_EQ(b.fx, c.fx);
  EXPECT_DOUBLE_EQ(b.dist[4], 0.03);
}
