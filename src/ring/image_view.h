// A read-only view of one video frame in any of the layouts ringdetect accepts, so that the
// colour steps can read camera formats (UYVY, I420, NV12) directly, without a conversion pass.
#pragma once

#include <cstdint>

namespace sf {
namespace ring {

enum class PixelLayout {
  RGB, // 3 bytes per pixel
  BGR,
  RGBx, // 4 bytes per pixel; the fourth byte (x or alpha) is ignored
  BGRx,
  xRGB,
  xBGR,
  UYVY, // packed 4:2:2
  YUY2,
  I420, // planar 4:2:0 (Y, U, V)
  NV12, // Y plane + interleaved UV plane
};

struct ImageView {
  PixelLayout layout = PixelLayout::RGB;
  int width = 0;
  int height = 0;
  const std::uint8_t *plane[3] = {nullptr, nullptr, nullptr};
  int stride[3] = {0, 0, 0}; // bytes per row of each plane
  bool bt709 = false;        // YUV matrix: BT.709 instead of BT.601
  bool full_range = false;   // YUV range: 0-255 (JPEG, MJPEG decoders) instead of 16-235 / 16-240
  // 4:2:0 (I420, NV12): each pixel's chroma placed by its luma (greenness, green_mask.h), as for
  // an encoder that averages the chroma over each cell; false: bilinear chroma (for a source that
  // drops chroma samples without filtering, where the luma model does worse).
  bool chroma_from_luma = true;
  // Where the subsampled chroma sits (GStreamer's chroma-site): horizontally on the even luma
  // column (co-sited) or halfway between it and the next (centred); 4:2:0 vertically on the even
  // luma row or halfway between two rows. The default is MPEG-2 (co-sited horizontally, centred
  // vertically), GStreamer's default for HD; JPEG / MJPEG decoders centre both.
  bool chroma_h_cosited = true;
  bool chroma_v_cosited = false;

  bool isYuv() const { return layout >= PixelLayout::UYVY; }
  bool valid() const { return width > 0 && height > 0 && plane[0] != nullptr; }
};

} // namespace ring
} // namespace sf
