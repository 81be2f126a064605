// Which end of the ring chain is the arm's base, from the image: the arm's tube continues well
// beyond its base ring (the rigid mount and the shaft behind it), but ends a short tip piece after
// its last ring. Used by the numbering when the `base-side` rule is `auto` and no track numbers
// the rings: the border rule alone (base = the end pointing at the nearer image border) numbers a
// whole chain the wrong way round when the tip runs out of the image and the base is in view.
#pragma once

#include "common/camera_model.h"
#include "ring/image_view.h"

#include <opencv2/core.hpp>

namespace sf {
namespace ring {

enum class TubeBeyond {
  Unknown = 0,   // the probe falls outside the image, the axis is too foreshortened, or too few
                 // usable samples
  Ends = -1,     // what lies beyond does not look like the tube next to the ring
  Continues = 1, // the tube's colour continues along the axis beyond the ring
};

struct TubeProbeParams {
  // Distances along the axis from the ring centre, in ring radii R, each plus R cot(beta) (beta
  // the angle between the axis and the viewing ray): seen obliquely, the tube's near surface at
  // axial position s hides the axis at about s + R cot(beta), so what the image shows at an axis
  // point's projection lies that much nearer the ring.
  // The probe, beyond the ring: from past a tip piece (the synthetic arm's is 4 mm plus a
  // hemispherical cap of one radius: 1.57 R) to well before the end of the base mount (30 mm
  // plus its cap: 5.3 R). A real arm whose tip piece beyond the last ring is longer than 2 R
  // reads as continuing at both ends, and the border rule decides.
  double probe_from = 2.0, probe_to = 3.4;
  // The reference: the tube on the chain side, past the band's half width.
  double reference_from = 0.3, reference_to = 0.9;
  double max_cot_beta = 1.5; // beyond this (axis within 34 deg of the ray): Unknown
  int samples = 9;
  // A probe point must lie this many ring radii (in the image) from the ring's centre.
  double min_image_offset_radii = 1.5;
  // Chromaticity distance (r, g of r+g+b) that still counts as the tube's colour: the tube is
  // grey-white, tissue red (r ~0.5-0.6); shading changes brightness, not chromaticity.
  double max_chroma_distance = 0.06;
  double min_fraction = 0.7; // of usable probe samples that must agree for Continues / Ends
  int min_value = 12;        // mean of r, g, b below this: too dark for a chromaticity
};

// center: ring centre (mm, camera frame); axis: unit arm axis at the ring pointing away from the
// chain (the direction to probe); ring_diameter, band_width in mm. Reads the raw image through
// cam.project (with distortion).
TubeBeyond tubeBeyond(const ImageView &img, const CameraModel &cam, const cv::Vec3d &center,
                      const cv::Vec3d &axis, double ring_diameter, double band_width,
                      const TubeProbeParams &p = TubeProbeParams());

} // namespace ring
} // namespace sf
