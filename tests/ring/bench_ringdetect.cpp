// ringdetect benchmark over synthetic scenes with exact ground truth (src/synth, the renderer of
// armsynthsrc): accuracy of the 3-D ring centre and normal at 40-80 mm, edge-ellipse centre
// error (the near half arcs of the bands on the arm; full arcs on rendered discs), detection
// rate against the visible fraction, false rings on ring-free frames, jitter on a static scene
// against a baseline that fits cv::fitEllipse to the raw contour, and time per 1920x1080 frame
// on one core against a naive full-frame HSV + fitEllipse detector and OpenCV's EDCircles.
//   meson test -C build --benchmark --suite ring   (or run build/tests/ring/bench_ringdetect)
// Options: --quick (fewer frames); --profile N: only detect() on N frames of the default scene
// (rendered first), for callgrind (with the detector's default track-edges;
// --profile-no-track-edges: without; --profile-uyvy, --profile-nv12: the frames in that format);
// --profile-bg N: the same on N ring-free frames (part C's four views in turn); --seed S: another
// RANSAC seed. RING_NO_TRACK_EDGES=1: every table with track-edges off. Diagnostics (environment):
// RING_BENCH_DIAG=1 prints a MISS line per missed ring (the stage that lost it) and an EDGE line
// per half-arc edge off by > 0.5 px; RING_BENCH_DUMP=dir writes those frames, their masks and the
// ring-free views; RING_BENCH_DEMO=1 instead runs the demo's scene (1280x720, 12 mm perturbation)
// and prints each ring's error (RING_BENCH_NOFIT=1: without the joint band fit; RING_VAL_MIN,
// RING_BAND_LEVEL, RING_CONTRAST override the thresholds); RING_BENCH_PLAIN=1 renders the arm
// scenes without specular light, noise, motion and wobble (=noise, =specular or =blur: only that
// one off, the same scenes otherwise); RING_BENCH_NOISE=sigma another sensor noise (DN) in the arm
// scenes; RING_PLATEAU_FROM, RING_PLATEAU_TO, RING_HALF_WINDOW the sub-pixel locator's plateau
// windows and search half-width (px); RING_PROP_SHADING=1 one shading factor per edge point;
// RING_LUMA_WEIGHT the edge image's darkness weight (0: greenness alone); with DIAG, EDGEX lines
// give each half-arc edge's
// size and centre error along its axes, DISC lines the size error on the rendered discs;
// RING_BENCH_HALFARC=1 prints the half-arc diagnosis table of bench_halfarc_diag.h after part A
// (and the arm scenes' NEES; with RING_BENCH_OFFBINS=1 also each edge's point offsets in 12 bins
// along its arc); with DIAG and DUMP each half-arc edge off by > 1.5 px is written as a 4x crop
// (true edges magenta, reported green); RING_CONTRAST_WEIGHTS=1 runs contrastWeighted();
// RING_BEND_ASYM the band fit's bend-asymmetry prior (0: symmetric);
// with it RING_BENCH_PROFILES=1 prints a PROF line (greenness profile across the true edge,
// background to band, -4..+4 px at 0.5 px) for each point within 3 px of the tube's outline;
// RING_OUTLINE_WEIGHT the band fit's outline weighting distance (px; 0, the default: off);
// RING_MAX_POINTS, RING_EDGE_SPACING, RING_SHIFT_SMOOTH override the band fit's points per edge,
// the sub-pixel point spacing and the plateau-shift averaging; RING_DARK_MARGIN the mask's dark
// rule (DN, 0: off).
#include "bench_halfarc_diag.h"
#include <gst/video/video.h>
#include "bench_scenes.h"
#include "ring_scene.h"
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <map>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/ximgproc/edge_drawing.hpp>

#include "ring/band_pose.h"
#include "ring/ring_detector.h"
#include "synth/scene_renderer.h"

using namespace sf::ring;

namespace {

// RING_BENCH_FORMAT=uyvy|uyvy-filtered|uyvy-box|uyvy-videoconvert|i420|i420-videoconvert|i420-jpeg|nv12|nv12-box|nv12-point
// (diagnosis): every detector of the run reads its frames in that camera format, converted from the
// rendered BGR (the conversion then counts in the timing tables; the accuracy tables are what
// matters in such a run).
PixelLayout g_format = PixelLayout::BGR;
bool g_filtered = false;     // uyvy-filtered: the chroma low-passed [1 2 1] / 4 before subsampling
bool g_uyvy_centred = false; // uyvy-box: each pair's mean chroma, sited between them (jpeg)
// nv12-box, nv12-point: 4:2:0 chroma as the 2x2 mean (chroma-site jpeg) or the top-left pixel
// (co-sited both ways) (sftest::Chroma420).
sftest::Chroma420 g_chroma420 = sftest::Chroma420::Mpeg2Filtered;
// The views say where the converter sited the chroma (ImageView::chroma_h_cosited, _v_cosited),
// as the element reads it from the caps; RING_BENCH_SITING=mpeg2 makes every view claim MPEG-2
// instead (a source whose caps do not say, diagnosis).
bool g_assume_mpeg2 = false;
// i420-jpeg: what jpegdec gives for a V4L2 MJPEG camera: I420, each 2x2 cell's mean chroma
// (libjpeg's h2v2 downsampling), centred (chroma-site jpeg), full range (colorimetry 1:4:0:0).
// RING_BENCH_RANGE=limited makes its views claim limited range (diagnosis).
bool g_full_range = false, g_assume_limited = false;
// RING_CHROMA_FROM_LUMA=0: 4:2:0 read with bilinear chroma (ImageView::chroma_from_luma).
bool g_chroma_from_luma = true;
// uyvy-videoconvert, i420-videoconvert: filtered UYVY (a capture card) or I420 (a decoded
// recording) converted back to BGR by GStreamer's own converter, as videoconvert does with its
// default settings in front of an RGB-only element: the detector then reads BGR, with the chroma
// upsampled by GStreamer.
GstVideoConverter *g_videoconvert = nullptr;
GstVideoInfo g_vc_in, g_vc_out;

GstVideoConverter *makeVideoconvert(GstVideoFormat from, int w, int h) {
  gst_init(nullptr, nullptr);
  gst_video_info_set_format(&g_vc_in, from, w, h);
  // The test converters' encoding: BT.601, 16-235.
  gst_video_colorimetry_from_string(&g_vc_in.colorimetry, "bt601");
  gst_video_info_set_format(&g_vc_out, GST_VIDEO_FORMAT_BGR, w, h);
  // NULL config: the converter's defaults, which videoconvert's properties default to (linear
  // chroma resampler, full chroma and matrix modes, no gamma or primaries conversion, 1 thread).
  GstVideoConverter *conv = gst_video_converter_new(&g_vc_in, &g_vc_out, nullptr);
  // Its response to flat grey (U = V = 128) at a few limited-range luma levels, against the
  // exact 255 / 219 (Y - 16), on a small frame of the same format.
  GstVideoInfo si, so;
  gst_video_info_set_format(&si, from, 16, 2);
  si.colorimetry = g_vc_in.colorimetry;
  gst_video_info_set_format(&so, GST_VIDEO_FORMAT_BGR, 16, 2);
  GstVideoConverter *small = gst_video_converter_new(&si, &so, nullptr);
  std::printf("GStreamer converter, grey Y -> B,G,R (exact):");
  for (const int y : {18, 30, 60, 126, 200, 235}) {
    std::vector<std::uint8_t> in(GST_VIDEO_INFO_SIZE(&si), 128), out(GST_VIDEO_INFO_SIZE(&so));
    GstBuffer *bi = gst_buffer_new_wrapped_full(GstMemoryFlags(0), in.data(), in.size(), 0,
                                                in.size(), nullptr, nullptr);
    GstBuffer *bo = gst_buffer_new_wrapped_full(GstMemoryFlags(0), out.data(), out.size(), 0,
                                                out.size(), nullptr, nullptr);
    GstVideoFrame fi, fo;
    if (gst_video_frame_map(&fi, &si, bi, GST_MAP_WRITE)) {
      // The luma samples: every other byte of UYVY from the second, the whole Y plane of I420.
      for (int r = 0; r < 2; ++r) {
        std::uint8_t *row = static_cast<std::uint8_t *>(GST_VIDEO_FRAME_PLANE_DATA(&fi, 0)) +
                            r * GST_VIDEO_FRAME_PLANE_STRIDE(&fi, 0);
        for (int x = 0; x < 16; ++x)
          row[from == GST_VIDEO_FORMAT_UYVY ? 2 * x + 1 : x] = static_cast<std::uint8_t>(y);
      }
      if (gst_video_frame_map(&fo, &so, bo, GST_MAP_WRITE)) {
        gst_video_converter_frame(small, &fi, &fo);
        const std::uint8_t *p =
            static_cast<const std::uint8_t *>(GST_VIDEO_FRAME_PLANE_DATA(&fo, 0));
        std::printf(" %d -> %d,%d,%d (%.1f);", y, p[0], p[1], p[2], (y - 16) * 255.0 / 219.0);
        gst_video_frame_unmap(&fo);
      }
      gst_video_frame_unmap(&fi);
    }
    gst_buffer_unref(bi);
    gst_buffer_unref(bo);
  }
  std::printf("\n");
  gst_video_converter_free(small);
  return conv;
}

// m (BGR) -> filtered UYVY or I420 -> BGR through GStreamer's converter, into out.
void throughVideoconvert(const cv::Mat &m, cv::Mat &out) {
  static thread_local std::vector<std::uint8_t> yuv;
  static thread_local cv::Mat rgb;
  cv::cvtColor(m, rgb, cv::COLOR_BGR2RGB); // the test converters take RGB
  GstVideoInfo in = g_vc_in;
  if (GST_VIDEO_INFO_FORMAT(&in) == GST_VIDEO_FORMAT_UYVY) {
    yuv = sftest::toUyvy(rgb, m.cols * 2, true);
  } else {
    int ys = 0, cs = 0;
    yuv = sftest::toI420(rgb, ys, cs);
    in.stride[0] = ys;
    in.stride[1] = in.stride[2] = cs;
    in.offset[1] = static_cast<gsize>(ys) * m.rows;
    in.offset[2] = in.offset[1] + static_cast<gsize>(cs) * ((m.rows + 1) / 2);
    in.size = yuv.size();
  }
  out.create(m.rows, m.cols, CV_8UC3);
  GstBuffer *bi = gst_buffer_new_wrapped_full(GST_MEMORY_FLAG_READONLY, yuv.data(), yuv.size(), 0,
                                              yuv.size(), nullptr, nullptr);
  GstBuffer *bo =
      gst_buffer_new_wrapped_full(GstMemoryFlags(0), out.data, out.total() * out.elemSize(), 0,
                                  out.total() * out.elemSize(), nullptr, nullptr);
  GstVideoFrame fi, fo;
  if (gst_video_frame_map(&fi, &in, bi, GST_MAP_READ)) {
    if (gst_video_frame_map(&fo, &g_vc_out, bo, GST_MAP_WRITE)) {
      gst_video_converter_frame(g_videoconvert, &fi, &fo);
      gst_video_frame_unmap(&fo);
    }
    gst_video_frame_unmap(&fi);
  }
  gst_buffer_unref(bi);
  gst_buffer_unref(bo);
}

// A view of the BGR frame m converted to layout (BGR: m itself), its bytes in buf. The format
// table and the profile read their formats through it; viewOf adds the run's videoconvert path.
ImageView convertedView(const cv::Mat &m, PixelLayout layout, bool filtered,
                        std::vector<std::uint8_t> &buf) {
  if (layout == PixelLayout::BGR || m.type() != CV_8UC3)
    return sftest::packedView(m, PixelLayout::BGR);
  // The test converters take RGB; the renderer's frames are BGR. (Before the fourteenth session
  // they were encoded as they were, with red and blue swapped: the camera-format figures of the
  // thirteenth session came from scenes with blue tissue and yellow-drifting band highlights.)
  static thread_local cv::Mat rgb;
  cv::cvtColor(m, rgb, cv::COLOR_BGR2RGB);
  ImageView v;
  if (layout == PixelLayout::UYVY) {
    buf = g_uyvy_centred ? sftest::toUyvyCentred(rgb, m.cols * 2)
                         : sftest::toUyvy(rgb, m.cols * 2, filtered);
    v.layout = layout;
    v.width = m.cols;
    v.height = m.rows;
    v.plane[0] = buf.data();
    v.stride[0] = m.cols * 2;
    v.chroma_h_cosited = !g_uyvy_centred || g_assume_mpeg2;
  } else {
    int ys = 0, cs = 0;
    buf = layout == PixelLayout::I420 ? sftest::toI420(rgb, ys, cs, g_chroma420, g_full_range)
                                      : sftest::toNv12(rgb, ys, cs, g_chroma420, g_full_range);
    v = sftest::planarView(buf, layout, m.cols, m.rows, ys, cs);
    v.full_range = g_full_range && !g_assume_limited;
    if (!g_assume_mpeg2) {
      v.chroma_h_cosited = g_chroma420 != sftest::Chroma420::Box;
      v.chroma_v_cosited = g_chroma420 == sftest::Chroma420::Point;
    }
  }
  v.chroma_from_luma = g_chroma_from_luma;
  return v;
}

ImageView viewOf(const cv::Mat &m) {
  // The view lives until the next call (each detect() call reads its frame before the next).
  static thread_local std::vector<std::uint8_t> buf;
  if (g_videoconvert && m.type() == CV_8UC3 && m.cols == g_vc_in.width &&
      m.rows == g_vc_in.height) {
    static thread_local cv::Mat converted;
    throughVideoconvert(m, converted);
    return sftest::packedView(converted, PixelLayout::BGR);
  }
  return convertedView(m, g_format, g_filtered, buf);
}

// --seed N: the RANSAC seed of every detector of the run (the detector's default otherwise).
std::uint32_t g_seed = 0;
void seeded(RingDetector &rd) {
  if (g_seed)
    rd.setSeed(g_seed);
}

// Thread CPU time (ms): the machine is shared, so wall-clock time would count other processes.
double cpuMs() {
  timespec t;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return t.tv_sec * 1e3 + t.tv_nsec * 1e-6;
}

struct Times {
  std::vector<double> v;
  void add(double ms) { v.push_back(ms); }
  double best() const { return v.empty() ? NAN : *std::min_element(v.begin(), v.end()); }
  double median() const {
    if (v.empty())
      return NAN;
    std::vector<double> s(v);
    std::nth_element(s.begin(), s.begin() + s.size() / 2, s.end());
    return s[s.size() / 2];
  }
  double mean() const {
    double m = 0;
    for (double x : v)
      m += x;
    return v.empty() ? NAN : m / v.size();
  }
};

// Ring numbering against the truth: numbered and right, numbered and wrong, left unnumbered.
struct Numbering {
  int right = 0, wrong = 0, unnumbered = 0;
  void add(const RingDetection &d, int truth) {
    if (d.index < 0)
      ++unnumbered;
    else if (d.index == truth)
      ++right;
    else
      ++wrong;
  }
};

using sftest::benchSceneAt;

using sftest::backgroundScene;

struct Match {
  const RingDetection *d = nullptr;
};

// Diagnosis overrides: the variable's value, when it is set, replaces the setting.
template <class T> void envNumber(const char *name, T &setting) {
  if (const char *v = std::getenv(name))
    setting = static_cast<T>(std::atof(v));
}
void envFlag(const char *name, bool &setting) {
  if (const char *v = std::getenv(name))
    setting = std::atoi(v) != 0;
}

// The detector's defaults for a scene's arm (ring diameter and band width).
RingDetectorParams paramsFor(const sf::synth::Scene &s, double firstPassSpacing) {
  RingDetectorParams p;
  if (std::getenv("RING_NO_TRACK_EDGES")) // diagnosis: the accuracy tables without track-edges
    p.temporal_start = false;
  p.first_pass_spacing = firstPassSpacing;
  p.ring_diameter_mm = s.arm.diameter;
  p.band_width_mm = s.arm.ring_width;
  // Diagnosis of the sub-pixel edge levels: RING_FLAT_LEVELS=1 is the former flat 2-px rule,
  // RING_LEVEL_OFFSET the px at which the plateau lines are read.
  if (std::getenv("RING_FLAT_LEVELS"))
    p.edges.sloped_plateaus = false;
  envNumber("RING_LEVEL_OFFSET", p.edges.level_offset);
  envNumber("RING_PLATEAU_FROM", p.edges.plateau_from);
  envNumber("RING_PLATEAU_TO", p.edges.plateau_to);
  envNumber("RING_HALF_WINDOW", p.edges.half_window);
  envFlag("RING_PROP_SHADING", p.edges.proportional_shading);
  envNumber("RING_LUMA_WEIGHT", p.edge_luma_weight);
  envNumber("RING_OUTLINE_WEIGHT", p.outline_weight_px); // e.g. 12 (opt-in; 0: off, the default)
  // RING_FOLLOW_WINDOWS=N: plateau windows that follow the crossing, N level updates (0: off).
  if (const char *v = std::getenv("RING_FOLLOW_WINDOWS")) {
    p.edges.follow_crossing = std::atoi(v) > 0;
    p.edges.follow_iterations = std::max(1, std::atoi(v));
  }
  // Diagnosis of the band model: RING_BEND_ASYM the prior of the bend asymmetry (rad, 0: the
  // symmetric model).
  envNumber("RING_BEND_ASYM", p.band_fit.bend_asym_prior_rad);
  // Diagnosis of the point information: RING_MAX_POINTS the band fit's points per edge,
  // RING_EDGE_SPACING the px of arc between sub-pixel points, RING_SHIFT_SMOOTH the plateau
  // shifts' averaging (points either side).
  envNumber("RING_MAX_POINTS", p.band_fit.max_points_per_edge);
  envNumber("RING_EDGE_SPACING", p.edges.spacing);
  envNumber("RING_SHIFT_SMOOTH", p.edges.shift_smoothing);
  // Diagnosis of the mask: RING_DARK_MARGIN the dark rule's margin (DN, 0: off; green_mask.h).
  envNumber("RING_DARK_MARGIN", p.colour.dark_margin);
  // Diagnosis of the detection rules: RING_OTHER_STARTS=0/1 the runner-up restarts of failed
  // edges, RING_MIN_EDGE_RATIO the size ratio two edges of one band need.
  envFlag("RING_OTHER_STARTS", p.other_starts);
  envFlag("RING_PAIR_REFIT", p.pair_refit);
  envNumber("RING_MIN_EDGE_RATIO", p.min_edge_size_ratio);
  // RING_MIN_BAND_THICKNESS, RING_MIN_RETRY_THICKNESS the band-thickness rules' fractions (0:
  // off).
  envNumber("RING_MIN_BAND_THICKNESS", p.min_band_thickness_fraction);
  envNumber("RING_MIN_RETRY_THICKNESS", p.min_retry_thickness_fraction);
  // RING_CONTRAST_WEIGHTS=1: the contrast-weighted band fit and its pose rules
  // (contrastWeighted()); the variables below override single settings after it.
  if (const char *v = std::getenv("RING_CONTRAST_WEIGHTS"))
    if (std::atoi(v) != 0)
      p = sf::ring::contrastWeighted(p);
  // RING_CONTRAST_POWER, RING_MIN_POINT_WEIGHT, RING_MAX_POINT_WEIGHT: the band fit's contrast
  // weights (power 0: equal weights).
  envNumber("RING_CONTRAST_POWER", p.band_fit.contrast_weight_power);
  envNumber("RING_MIN_POINT_WEIGHT", p.band_fit.min_point_weight);
  envNumber("RING_MAX_POINT_WEIGHT", p.band_fit.max_point_weight);
  // RING_COV_WEIGHTS=1 a weighted fit's covariance with its weights; RING_COV_CALIBRATION,
  // RING_EDGE_OFFSET_PX the centre covariance's calibration factor and per-edge offset term;
  // RING_INDET_COST_RATIO, RING_MAX_SIGMA_FRACTION the pose rules' cost ratio and sigma limit.
  envFlag("RING_COV_WEIGHTS", p.covariance_weights);
  envNumber("RING_COV_CALIBRATION", p.covariance.calibration);
  envNumber("RING_EDGE_OFFSET_PX", p.covariance.edge_offset_px);
  envNumber("RING_INDET_COST_RATIO", p.band_indeterminate_cost_ratio);
  envNumber("RING_MAX_SIGMA_FRACTION", p.band_max_sigma_fraction);
  return p;
}

const RingDetection *match(const std::vector<RingDetection> &det, const sf::synth::TruthRing &t) {
  const RingDetection *best = nullptr;
  double bd = 15.0;
  for (const auto &d : det) {
    const double e = cv::norm(d.image_center - t.projected_center);
    if (e < bd) {
      bd = e;
      best = &d;
    }
  }
  return best;
}

double rms(const std::vector<double> &v) {
  double s = 0;
  for (double x : v)
    s += x * x;
  return v.empty() ? NAN : std::sqrt(s / v.size());
}

// Baseline: cv::fitEllipse on the raw (integer, full-resolution) contour of each band edge (of
// the BGR frame, also in a RING_BENCH_FORMAT run).
bool baselineCentre(const cv::Mat &bgr, const sf::CameraModel &cam, double D, double w,
                    std::vector<cv::Vec3d> &centres, std::vector<cv::Point2d> &px) {
  cv::Mat mask;
  greenMask(sftest::packedView(bgr, PixelLayout::BGR), GreenThresholds(),
            cv::Rect(0, 0, bgr.cols, bgr.rows), 1, mask);
  std::vector<BandCandidate> c;
  findBandCandidates(mask, 1, {0, 0}, BandRules(), c);
  centres.clear();
  px.clear();
  for (const auto &bc : c) {
    CirclePose s[2][2];
    int ok = 0;
    for (int k = 0; k < 2; ++k) {
      if (bc.edge[k].size() < 6)
        break;
      std::vector<cv::Point2f> p;
      for (const auto &q : bc.edge[k])
        p.emplace_back(static_cast<float>(q.x), static_cast<float>(q.y));
      const cv::RotatedRect r = cv::fitEllipse(p);
      Ellipse e;
      e.cx = r.center.x;
      e.cy = r.center.y;
      e.a = 0.5 * std::max(r.size.width, r.size.height);
      e.b = 0.5 * std::min(r.size.width, r.size.height);
      e.theta = (r.size.width >= r.size.height ? r.angle : r.angle + 90) * CV_PI / 180;
      if (circlePosesFromEllipse(e, cam, 0.5 * D, s[k]) == 2)
        ++ok;
    }
    BandPose bp;
    if (ok == 2 && bandPoseFromEdges(s[0], s[1], w, 60, 0, bp)) {
      centres.push_back(bp.center);
      px.push_back(projectUndistorted(cam, bp.center));
    }
  }
  return !centres.empty();
}

// Centre covariance against the truth (issues 4 and 9): NEES = e^T C^-1 e of the 3-D centre
// error e; a consistent covariance gives mean 3 and 1 % beyond chi^2_3(99 %) = 11.34.
struct NeesStats {
  struct Bin {
    std::vector<double> nees, smax, err;
    int big = 0, bigWide = 0, inflated = 0, noCov = 0;
  };
  std::map<int, Bin> bins; // by distance: 10 mm below 80 mm, 40 mm above
  static int binOf(double z) {
    return z < 80 ? static_cast<int>(z / 10) * 10 : static_cast<int>(z / 40) * 40;
  }
  static int widthOf(int b) { return b < 80 ? 10 : 40; }
  void add(const RingDetection &d, const cv::Vec3d &truth) {
    Bin &b = bins[binOf(cv::norm(truth))];
    if (!d.has_cov) {
      ++b.noCov;
      return;
    }
    const cv::Vec3d e = d.center - truth;
    cv::Matx33d ci;
    if (cv::invert(d.center_cov, ci, cv::DECOMP_CHOLESKY) == 0) {
      ++b.noCov;
      return;
    }
    cv::Vec3d ev;
    cv::eigen(cv::Mat(d.center_cov), ev);
    const double smax = std::sqrt(std::max(0.0, ev[0]));
    b.nees.push_back((e.t() * ci * e)(0));
    b.smax.push_back(smax);
    b.err.push_back(cv::norm(e));
    if (cv::norm(e) > 3) {
      ++b.big;
      b.bigWide += smax > 1.0;
    }
    b.inflated += d.branch_inflated;
  }
  static double mean(const std::vector<double> &v) {
    double m = 0;
    for (double x : v)
      m += x;
    return v.empty() ? NAN : m / v.size();
  }
  static double quantile(std::vector<double> v, double q) {
    if (v.empty())
      return NAN;
    const size_t k = std::min(v.size() - 1, static_cast<size_t>(q * v.size()));
    std::nth_element(v.begin(), v.begin() + k, v.end());
    return v[k];
  }
  static double median(const std::vector<double> &v) { return quantile(v, 0.5); }
  void print(const char *set) const {
    Bin all;
    for (const auto &kv : bins) {
      const Bin &b = kv.second;
      int beyond = 0;
      for (double x : b.nees)
        beyond += x > 11.34;
      std::printf("| %s, %d-%d mm | %zu | %.2f | %.2f | %.1f | %.1f %% | %.3f | %.3f | %d (%d) | "
                  "%d | %d |\n",
                  set, kv.first, kv.first + widthOf(kv.first), b.nees.size(), mean(b.nees),
                  median(b.nees), quantile(b.nees, 0.99),
                  100.0 * beyond / std::max<size_t>(1, b.nees.size()), median(b.smax), rms(b.err),
                  b.big, b.bigWide, b.inflated, b.noCov);
      all.nees.insert(all.nees.end(), b.nees.begin(), b.nees.end());
      all.smax.insert(all.smax.end(), b.smax.begin(), b.smax.end());
      all.err.insert(all.err.end(), b.err.begin(), b.err.end());
      all.big += b.big;
      all.bigWide += b.bigWide;
      all.inflated += b.inflated;
      all.noCov += b.noCov;
    }
    int beyond = 0;
    for (double x : all.nees)
      beyond += x > 11.34;
    std::printf(
        "| %s, all | %zu | %.2f | %.2f | %.1f | %.1f %% | %.3f | %.3f | %d (%d) | %d | %d |\n", set,
        all.nees.size(), mean(all.nees), median(all.nees), quantile(all.nees, 0.99),
        100.0 * beyond / std::max<size_t>(1, all.nees.size()), median(all.smax), rms(all.err),
        all.big, all.bigWide, all.inflated, all.noCov);
  }
};

} // namespace

// Why a ring was missed (RING_BENCH_DIAG=1): which stage lost it. Stages are re-run with the
// public units on the same frame: band candidates near the ring's truth edges, then the
// detector with relaxed acceptance (one edge enough, any band consistency).
static void diagnoseMiss(const sf::synth::RenderedFrame &fr, const sf::synth::TruthRing &t,
                         const RingDetector &rd, const RingDetectorParams &p, double dist, int k,
                         int f) {
  const DetectorStats &st = rd.stats();
  std::vector<BandCandidate> cands;
  cv::Mat mask;
  greenMask(viewOf(fr.bgr), p.colour, cv::Rect(0, 0, fr.bgr.cols, fr.bgr.rows), p.coarse_step,
            mask);
  BandRejects rej;
  findBandCandidates(mask, p.coarse_step, {0, 0}, p.rules, cands, &rej);
  // Candidate edges lying on a truth edge conic (median algebraic distance, ~px).
  int near = 0;
  for (const auto &c : cands)
    for (int e = 0; e < 2; ++e) {
      if (c.edge[e].size() < 6)
        continue;
      std::vector<double> dd;
      for (const auto &q : c.edge[e]) {
        double best = 1e9;
        for (int te = 0; te < 2; ++te) {
          const auto &pe = t.edges[te];
          Ellipse el;
          el.cx = pe.cx;
          el.cy = pe.cy;
          el.a = pe.a;
          el.b = pe.b;
          el.theta = pe.angle_deg * CV_PI / 180;
          best = std::min(best, std::abs(orthogonalDistance(el, q)));
        }
        dd.push_back(best);
      }
      std::nth_element(dd.begin(), dd.begin() + dd.size() / 2, dd.end());
      if (dd[dd.size() / 2] < 2.5)
        ++near;
    }
  RingDetector relaxed;
  seeded(relaxed);
  relaxed.setCamera(&fr.truth.camera);
  RingDetectorParams rp = p;
  rp.min_edges = 1;
  rp.max_band_score = 1e9;
  rp.max_residual_px = 3;
  rp.min_inlier_ratio = 0.2;
  rp.min_arc_fraction = 0.02;
  relaxed.setParams(rp);
  std::vector<RingDetection> det;
  relaxed.detect(viewOf(fr.bgr), det);
  const RingDetection *d = match(det, t);
  std::printf("MISS dist=%.0f scene=%d frame=%d ring=%d z=%.1f vis=%.2f b/a=%.3f,%.3f "
              "a=%.0f px | cands=%d (rejects area %d size %d elong %d thick %d) edges near "
              "truth=%d | fitted=%d accepted=%d rings=%d indeterminate=%d | relaxed: %s",
              dist, k, f, t.index, cv::norm(t.center), t.visible_fraction,
              t.edges[0].b / t.edges[0].a, t.edges[1].b / t.edges[1].a, t.edges[0].a, st.candidates,
              rej.area, rej.size, rej.elongation, rej.thickness, near, st.edges_fitted,
              st.edges_accepted, st.rings, st.indeterminate, d ? "found" : "missed");
  if (const char *dir = std::getenv("RING_BENCH_DUMP")) {
    char name[512];
    std::snprintf(name, sizeof name, "%s/miss_d%.0f_s%d_f%d_r%d.png", dir, dist, k, f, t.index);
    cv::Mat crop = fr.bgr.clone();
    cv::ellipse(crop, cv::Point2d(t.edges[0].cx - 0.5, t.edges[0].cy - 0.5),
                cv::Size2d(t.edges[0].a, t.edges[0].b), t.edges[0].angle_deg, 0, 360,
                cv::Scalar(255, 0, 255), 1);
    cv::imwrite(name, crop);
    cv::imwrite(std::string(name) + ".mask.png", mask);
  }
  if (d)
    std::printf(" (edges %d rms %.2f inl %.2f arc %.2f err %.2f mm)", d->n_edges, d->residual_px,
                d->inlier_ratio, d->arc_fraction,
                d->has_pose ? cv::norm(d->center - t.center) : -1.0);
  std::printf("\n");
}

int main(int argc, char **argv) {
  bool quick = false, cases = false, armOnly = false;
  double firstPassSpacing = RingDetectorParams().first_pass_spacing;
  int profileFrames = 0;
  bool profileBackground = false;
  double profileStep = 0.24;   // s between profiled frames (0.04: consecutive frames at 25 Hz)
  bool profileTemporal = true; // --profile-no-track-edges: temporal_start (track-edges) off
  bool profileUyvy = false;    // --profile-uyvy: the frames as UYVY (DeckLink), read in place
  bool profileNv12 = false;    // --profile-nv12: the frames as NV12 (V4L2), read in place
  for (int i = 1; i < argc; ++i) {
    quick = quick || std::strcmp(argv[i], "--quick") == 0;
    cases = cases || std::strcmp(argv[i], "--cases") == 0;
    armOnly = armOnly || std::strcmp(argv[i], "--arm-only") == 0;
    if (std::strcmp(argv[i], "--first-pass-spacing") == 0 && i + 1 < argc)
      firstPassSpacing = std::atof(argv[++i]);
    if (std::strcmp(argv[i], "--profile") == 0 && i + 1 < argc)
      profileFrames = std::atoi(argv[++i]);
    if (std::strcmp(argv[i], "--profile-no-track-edges") == 0)
      profileTemporal = false;
    if (std::strcmp(argv[i], "--profile-uyvy") == 0)
      profileUyvy = true;
    if (std::strcmp(argv[i], "--profile-nv12") == 0)
      profileNv12 = true;
    if (std::strcmp(argv[i], "--seed") == 0 && i + 1 < argc)
      g_seed = static_cast<std::uint32_t>(std::strtoul(argv[++i], nullptr, 10));
    if (std::strcmp(argv[i], "--profile-step") == 0 && i + 1 < argc)
      profileStep = std::atof(argv[++i]);
    if (std::strcmp(argv[i], "--profile-bg") == 0 && i + 1 < argc) {
      profileFrames = std::atoi(argv[++i]);
      profileBackground = true;
    }
  }
  if (const char *c = std::getenv("RING_CHROMA_FROM_LUMA"))
    g_chroma_from_luma = std::atoi(c) != 0;
  if (const char *f = std::getenv("RING_BENCH_FORMAT")) {
    g_filtered = std::strcmp(f, "uyvy-filtered") == 0;
    g_uyvy_centred = std::strcmp(f, "uyvy-box") == 0;
    if (const char *st = std::getenv("RING_BENCH_SITING"))
      g_assume_mpeg2 = std::strcmp(st, "mpeg2") == 0;
    if (std::strcmp(f, "uyvy") == 0 || g_filtered || g_uyvy_centred)
      g_format = PixelLayout::UYVY;
    else if (std::strcmp(f, "i420") == 0)
      g_format = PixelLayout::I420;
    else if (std::strcmp(f, "i420-jpeg") == 0) {
      g_format = PixelLayout::I420;
      g_chroma420 = sftest::Chroma420::Box;
      g_full_range = true;
      if (const char *r = std::getenv("RING_BENCH_RANGE"))
        g_assume_limited = std::strcmp(r, "limited") == 0;
    } else if (std::strcmp(f, "nv12") == 0)
      g_format = PixelLayout::NV12;
    else if (std::strcmp(f, "nv12-box") == 0 || std::strcmp(f, "nv12-point") == 0) {
      g_format = PixelLayout::NV12;
      g_chroma420 = f[5] == 'b' ? sftest::Chroma420::Box : sftest::Chroma420::Point;
    } else if (std::strcmp(f, "uyvy-videoconvert") == 0 || std::strcmp(f, "i420-videoconvert") == 0)
      g_videoconvert = makeVideoconvert(f[0] == 'u' ? GST_VIDEO_FORMAT_UYVY : GST_VIDEO_FORMAT_I420,
                                        1920, 1080); // the benchmark's frames
    if (g_format != PixelLayout::BGR || g_videoconvert)
      std::printf("RING_BENCH_FORMAT=%s: every frame converted to it before detection (the "
                  "timing tables include the conversion)\n",
                  f);
  }
  if (profileFrames > 0) {
    // Profiling (e.g. valgrind --tool=callgrind --toggle-collect='*RingDetector::detect*'):
    // only detect() on frames of the default scene, rendered beforehand.
    sf::synth::Scene s;
    s.seed = 500;
    s.sensor.noise_sigma = 2.0;
    sf::synth::SceneRenderer ren;
    sf::synth::RenderedFrame fr;
    sf::synth::RenderOptions ro;
    ro.mask = false;
    ren.configure(s, 1920, 1080);
    std::vector<cv::Mat> frames;
    for (int f = 0; f < profileFrames; ++f) {
      if (profileBackground) // --profile-bg: the four ring-free views of part C in turn
        ren.configure(backgroundScene(f % 4), 1920, 1080);
      ren.render(f, profileStep * f, fr, ro);
      frames.push_back(fr.bgr.clone());
    }
    RingDetector rd;
    seeded(rd);
    rd.setCamera(&ren.camera());
    RingDetectorParams pp = paramsFor(s, firstPassSpacing);
    pp.temporal_start = profileTemporal;
    rd.setParams(pp);
    std::vector<RingDetection> det;
    size_t rings = 0;
    int fitted = 0, predicted = 0, altFits = 0, altCarried = 0;
    std::vector<std::vector<std::uint8_t>> uyvy(frames.size());
    std::vector<ImageView> views;
    for (size_t fi = 0; fi < frames.size(); ++fi)
      views.push_back(convertedView(frames[fi],
                                    profileUyvy   ? PixelLayout::UYVY
                                    : profileNv12 ? PixelLayout::NV12
                                                  : PixelLayout::BGR,
                                    false, uyvy[fi]));
    const double t0 = cpuMs();
    for (const ImageView &v : views) {
      rd.detect(v, det);
      rings += det.size();
      fitted += rd.stats().edges_fitted;
      predicted += rd.stats().edges_predicted_start;
      altFits += rd.stats().alt_fits;
      altCarried += rd.stats().alt_fits_carried;
    }
    std::printf("profile: %d frames, %zu rings, %.2f ms per frame; edges started by RANSAC %d, "
                "from last frame %d; other-branch band fits %d, carried %d\n",
                profileFrames, rings, (cpuMs() - t0) / profileFrames, fitted, predicted, altFits,
                altCarried);
    return 0;
  }
  const bool diag = std::getenv("RING_BENCH_DIAG") != nullptr;
  const bool halfarc = std::getenv("RING_BENCH_HALFARC") != nullptr;
  sftest::HalfArcDiag halfarcDiag;
  if (std::getenv("RING_BENCH_DEMO")) {
    sf::synth::Scene s;
    sf::synth::Perturbation pert;
    pert.start_s = 0.96;
    pert.end_s = 1.68;
    pert.amount_mm = 12;
    s.perturbations.push_back(pert);
    sf::synth::SceneRenderer ren;
    sf::synth::RenderedFrame fr;
    sf::synth::RenderOptions ro;
    ro.mask = false;
    ren.configure(s, 1280, 720);
    RingDetector rd;
    seeded(rd);
    rd.setCamera(&ren.camera());
    RingDetectorParams p;
    p.ring_diameter_mm = s.arm.diameter;
    p.band_width_mm = s.arm.ring_width;
    p.band_refine = std::getenv("RING_BENCH_NOFIT") == nullptr;
    if (const char *v = std::getenv("RING_VAL_MIN"))
      p.colour.val_min = std::atof(v);
    if (const char *v = std::getenv("RING_BAND_LEVEL"))
      p.edges.min_band_level = std::atof(v);
    if (const char *v = std::getenv("RING_CONTRAST"))
      p.edges.min_contrast = std::atof(v);
    rd.setParams(p);
    std::vector<RingDetection> det;
    for (int f = 0; f < 60; ++f) {
      ren.render(f, f / 25.0, fr, ro);
      std::fprintf(stderr, "frame %d", f);
      for (const auto &c : fr.truth.connectors)
        std::fprintf(stderr, " conn %d dev %.2f", c.index, cv::norm(c.actual - c.commanded));
      std::fprintf(stderr, "\n");
      rd.detect(viewOf(fr.bgr), det);
      for (const auto &t : fr.truth.rings) {
        const RingDetection *d = match(det, t);
        if (!d || !d->has_pose)
          continue;
        std::fprintf(
            stderr,
            "f %d ring %d idx %d z %.1f b/a %.3f err %.3f mm alt %.3f mm nerr %.2f cue %s\n", f,
            t.index, d->index, cv::norm(t.center), t.edges[0].b / t.edges[0].a,
            cv::norm(d->center - t.center), cv::norm(d->alt_center - t.center),
            axisAngleDeg(d->normal, t.normal), ambiguityCueName(d->cue));
      }
    }
    return 0;
  }
  cv::setNumThreads(1);
  const int W = 1920, H = 1080;
  sf::synth::SceneRenderer ren;
  sf::synth::RenderedFrame fr;
  sf::synth::RenderOptions ro;
  ro.mask = false;
  std::vector<RingDetection> det;

  // ---- A. accuracy and detection over scenes at 40..80 mm
  std::map<int, std::vector<double>> cErr, nErr; // by 10-mm bin of the ring's distance
  std::vector<double> cAll, nAll, eHalf;
  // Half arcs of rings at 40-80 mm / beyond 80 mm; the pose-less rings' edges at 40-80 mm.
  std::vector<double> eHalfWork, eHalfFar, eNoPoseWork;
  std::vector<double> eNoPose; // half-arc edges of rings reported without a pose (indeterminate)
  int noPose = 0;
  NeesStats neesA;
  std::vector<double> edgeOffset; // per matched edge: mean of its semi-axis errors (px)
  int visBins[5] = {0}, visHit[5] = {0};
  Numbering numA;
  int falseInScenes = 0;
  Times tArm;
  int frames = 0;
  const int perDist = quick ? 2 : 6;
  for (double dist : {40.0, 50.0, 60.0, 70.0, 80.0})
    for (int k = 0; k < perDist; ++k) {
      sf::synth::Scene s = sftest::benchArmScene(dist, k); // instrument in every third scene
      if (const char *plain = std::getenv("RING_BENCH_PLAIN")) {
        // diagnosis: no specular light, no noise, no blur; "noise", "specular" or "blur": only
        // that one off (the scenes' motion unchanged, so the same rings are measured)
        const std::string only = plain;
        const bool all = only != "noise" && only != "specular" && only != "blur";
        if (all || only == "specular")
          s.light.specular = 0;
        if (all || only == "noise")
          s.sensor.noise_sigma = 0;
        if (all || only == "blur")
          s.sensor.motion_blur = 1; // one sub-frame: off
        if (all) {
          s.animate = false;
          s.camera.wobble_mm = 0;
        }
      }
      if (const char *v = std::getenv("RING_BENCH_NOISE")) // diagnosis: another sensor noise
        s.sensor.noise_sigma = std::atof(v);
      ren.configure(s, W, H);
      RingDetector rd;
      seeded(rd);
      rd.setCamera(&ren.camera());
      const RingDetectorParams p = paramsFor(s, firstPassSpacing);
      rd.setParams(p);
      for (int f = 0; f < 3; ++f) {
        ren.render(f, 0.4 * k + 0.04 * f, fr, ro);
        const double t0 = cpuMs();
        rd.detect(viewOf(fr.bgr), det);
        tArm.add(cpuMs() - t0);
        ++frames;
        std::vector<bool> used(det.size(), false);
        for (const auto &t : fr.truth.rings) {
          if (!t.in_view)
            continue;
          const int bin = std::min(4, static_cast<int>(t.visible_fraction * 5));
          visBins[bin]++;
          const RingDetection *d = match(det, t);
          if (!d) {
            if (diag && t.visible_fraction >= 0.4)
              diagnoseMiss(fr, t, rd, p, dist, k, f);
            continue;
          }
          used[d - det.data()] = true;
          visHit[bin]++;
          numA.add(*d, t.index);
          if (t.visible_fraction >= 0.4 && d->pose_indeterminate) {
            ++noPose;
            const double zt = cv::norm(t.center);
            for (int e = 0; e < d->n_edges; ++e) {
              eNoPose.push_back(std::min(std::hypot(d->edges[e].ellipse.cx - t.edges[0].cx,
                                                    d->edges[e].ellipse.cy - t.edges[0].cy),
                                         std::hypot(d->edges[e].ellipse.cx - t.edges[1].cx,
                                                    d->edges[e].ellipse.cy - t.edges[1].cy)));
              if (zt >= 40 && zt <= 80)
                eNoPoseWork.push_back(eNoPose.back());
            }
            if (diag)
              std::printf("NOPOSE dist=%.0f scene=%d frame=%d ring=%d z=%.1f b/a=%.3f\n", dist, k,
                          f, t.index, cv::norm(t.center), t.edges[0].b / t.edges[0].a);
          }
          if (t.visible_fraction < 0.4 || !d->has_pose)
            continue;
          if (halfarc)
            halfarcDiag.add(fr, t, *d, ren.camera(), p, viewOf(fr.bgr), diag);
          const double z = cv::norm(t.center);
          const double ce = cv::norm(d->center - t.center), ne = axisAngleDeg(d->normal, t.normal);
          neesA.add(*d, t.center);
          if (z >= 40 && z <= 80) {
            cAll.push_back(ce);
            nAll.push_back(ne);
            cErr[static_cast<int>(z / 10) * 10].push_back(ce);
            nErr[static_cast<int>(z / 10) * 10].push_back(ne);
          }
          for (int e = 0; e < d->n_edges; ++e) {
            double best = 1e9;
            int bq = 0;
            for (int q = 0; q < 2; ++q) {
              const double eq = std::hypot(d->edges[e].ellipse.cx - t.edges[q].cx,
                                           d->edges[e].ellipse.cy - t.edges[q].cy);
              if (eq < best) {
                best = eq;
                bq = q;
              }
            }
            if (diag && best > 0.3) {
              const Ellipse &me = d->edges[e].ellipse;
              const auto &te = t.edges[bq];
              const double th = te.angle_deg * CV_PI / 180;
              const double dx = me.cx - te.cx, dy = me.cy - te.cy;
              std::printf("EDGEX e%d->t%d da %.2f db %.2f d_major %.2f d_minor %.2f z %.1f\n", e,
                          bq, me.a - te.a, me.b - te.b, dx * std::cos(th) + dy * std::sin(th),
                          -dx * std::sin(th) + dy * std::cos(th), z);
            }
            eHalf.push_back(best);
            (z >= 40 && z <= 80 ? eHalfWork : eHalfFar).push_back(best);
            edgeOffset.push_back(0.5 * (d->edges[e].ellipse.a - t.edges[bq].a +
                                        d->edges[e].ellipse.b - t.edges[bq].b));
            if (diag && best > 1.5 && std::getenv("RING_BENCH_DUMP")) {
              // The frame around the ring, 4x: true edges magenta, reported green.
              const auto &te = t.edges[bq];
              const int hw = static_cast<int>(te.a) + 20;
              const cv::Rect roi = cv::Rect(static_cast<int>(te.cx) - hw,
                                            static_cast<int>(te.cy) - hw, 2 * hw, 2 * hw) &
                                   cv::Rect(0, 0, fr.bgr.cols, fr.bgr.rows);
              cv::Mat big;
              cv::resize(fr.bgr(roi), big, cv::Size(), 4, 4, cv::INTER_NEAREST);
              auto draw = [&](double cx, double cy, double a, double b, double ang,
                              cv::Scalar col) {
                cv::ellipse(big,
                            cv::Point2d(4 * (cx - 0.5 - roi.x) + 1.5, 4 * (cy - 0.5 - roi.y) + 1.5),
                            cv::Size2d(4 * a, 4 * b), ang, 0, 360, col, 1);
              };
              for (int q = 0; q < 2; ++q)
                draw(t.edges[q].cx, t.edges[q].cy, t.edges[q].a, t.edges[q].b, t.edges[q].angle_deg,
                     cv::Scalar(255, 0, 255));
              for (int q = 0; q < d->n_edges; ++q)
                draw(d->edges[q].ellipse.cx, d->edges[q].ellipse.cy, d->edges[q].ellipse.a,
                     d->edges[q].ellipse.b, d->edges[q].ellipse.theta * 180 / CV_PI,
                     cv::Scalar(0, 255, 0));
              char name[512];
              std::snprintf(name, sizeof name, "%s/edge_d%.0f_s%d_f%d_r%d_e%d.png",
                            std::getenv("RING_BENCH_DUMP"), dist, k, f, t.index, e);
              cv::imwrite(name, big);
            }
            if (diag && best > 0.5)
              std::printf("EDGE dist=%.0f scene=%d frame=%d ring=%d z=%.1f b/a=%.3f a=%.0f "
                          "err=%.2f px centre err %.3f mm cue %s\n",
                          dist, k, f, t.index, z, t.edges[0].b / t.edges[0].a, t.edges[0].a, best,
                          ce, ambiguityCueName(d->cue));
          }
        }
        for (size_t i = 0; i < det.size(); ++i)
          if (!used[i]) {
            ++falseInScenes;
            if (diag)
              std::printf(
                  "UNMATCHED dist=%.0f scene=%d frame=%d at (%.0f,%.0f) pose %d a=%.0f b/a=%.3f\n",
                  dist, k, f, det[i].image_center.x, det[i].image_center.y, det[i].has_pose,
                  det[i].edges[0].ellipse.a, det[i].edges[0].ellipse.b / det[i].edges[0].ellipse.a);
          }
        if (cases) {
          std::printf("case d=%.0f k=%d f=%d:", dist, k, f);
          for (const auto &t : fr.truth.rings) {
            const RingDetection *d = t.in_view ? match(det, t) : nullptr;
            std::printf(" [truth %d vis %.2f px (%.0f,%.0f) -> %s%d]", t.index, t.visible_fraction,
                        t.projected_center.x, t.projected_center.y, d ? "" : "missed ",
                        d ? d->index : -9);
          }
          std::printf("\n");
        }
      }
    }

  if (halfarc) {
    halfarcDiag.print();
    neesA.print("arm scenes");
  }
  if (armOnly) {
    // One line of part A's figures (bench_seed_spread.sh runs this for several RANSAC seeds).
    int v40 = 0, h40 = 0;
    for (int b = 2; b < 5; ++b) {
      v40 += visBins[b];
      h40 += visHit[b];
    }
    double worst = 0;
    for (double c : cAll)
      worst = std::max(worst, c);
    std::printf("| %u | %.3f (n=%zu) | %.3f | %.2f | %.3f (n=%zu) | %.3f (n=%zu) | %d/%d | %d | "
                "%d/%d | %d |\n",
                g_seed, rms(cAll), cAll.size(), worst, rms(nAll), rms(eHalf), eHalf.size(),
                rms(eHalfWork), eHalfWork.size(), h40, v40, noPose, numA.wrong,
                numA.wrong + numA.right, falseInScenes);
    return 0;
  }

  // ---- B. full arcs: rendered green elliptical discs on tissue colour, edge pipeline only
  std::vector<double> eFull;
  {
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> U(0, 1);
    std::normal_distribution<double> N(0, 2.0);
    for (int t = 0; t < (quick ? 10 : 40); ++t) {
      Ellipse e;
      e.cx = 300 + 40 * U(rng);
      e.cy = 200 + 40 * U(rng);
      e.a = 60 + 80 * U(rng);
      e.b = e.a * (0.3 + 0.6 * U(rng));
      e.theta = CV_PI * U(rng);
      cv::Mat img(420, 640, CV_8UC3);
      const Conic q = e.conic();
      for (int j = 0; j < img.rows; ++j)
        for (int i = 0; i < img.cols; ++i) {
          int in = 0;
          for (int sj = 0; sj < 4; ++sj)
            for (int si = 0; si < 4; ++si) {
              const double x = i + (si + 0.5) / 4, y = j + (sj + 0.5) / 4;
              in += q[0] * x * x + q[1] * x * y + q[2] * y * y + q[3] * x + q[4] * y + q[5] < 0;
            }
          const double a = in / 16.0;
          const cv::Vec3d bg(60, 75, 170), fg(70, 160, 45); // BGR tissue, BGR green
          const cv::Vec3d c = a * fg + (1 - a) * bg;
          img.at<cv::Vec3b>(j, i) = cv::Vec3b(cv::saturate_cast<uchar>(c[0] + N(rng)),
                                              cv::saturate_cast<uchar>(c[1] + N(rng)),
                                              cv::saturate_cast<uchar>(c[2] + N(rng)));
        }
      cv::Mat G, Gb;
      edgeImage(viewOf(img), cv::Rect(0, 0, img.cols, img.rows),
                RingDetectorParams().edge_luma_weight, G);
      cv::GaussianBlur(G, Gb, cv::Size(5, 5), 0.8, 0.8, cv::BORDER_REPLICATE);
      Ellipse start = e;
      start.cx += 0.8;
      start.a += 0.7;
      std::vector<cv::Point2d> pts;
      subpixelEdgesAlongEllipse(Gb, {0, 0}, start, 0, 2 * CV_PI, nullptr, EdgeSearchParams(), pts);
      GeometricResult g;
      if (refineEllipseGeometric(pts, start, GeometricParams(), g)) {
        eFull.push_back(std::hypot(g.ellipse.cx - e.cx, g.ellipse.cy - e.cy));
        if (diag)
          std::printf("DISC da %.3f db %.3f\n", g.ellipse.a - e.a, g.ellipse.b - e.b);
      }
    }
  }

  // ---- C. false rings on ring-free frames (tissue, highlights, a green-ish instrument): four
  // views away from the arm, each with a differently coloured, swaying green-ish instrument at
  // its own distance and exposure, 250 frames each (quick: 10 each).
  int falseRings = 0, bgFrames = 0;
  double bgDetectMs = 0;
  {
    const int per = quick ? 10 : 250;
    for (int v = 0; v < 4; ++v) {
      ren.configure(backgroundScene(v), W, H);
      RingDetector rd;
      seeded(rd);
      rd.setCamera(&ren.camera());
      for (int f = 0; f < per; ++f) {
        ren.render(f, 0.05 * f, fr, ro);
        const double t0 = cpuMs();
        rd.detect(viewOf(fr.bgr), det);
        bgDetectMs += cpuMs() - t0;
        if (f == 0 && std::getenv("RING_BENCH_DUMP"))
          cv::imwrite(std::string(std::getenv("RING_BENCH_DUMP")) + "/bg" + std::to_string(v) +
                          ".png",
                      fr.bgr);
        bool armVisible = false;
        for (const auto &t : fr.truth.rings)
          armVisible = armVisible || t.in_view;
        if (armVisible)
          continue; // not a ring-free frame
        falseRings += static_cast<int>(det.size());
        ++bgFrames;
      }
    }
  }

  // ---- D. jitter on a static scene, against cv::fitEllipse on the raw contour
  std::vector<double> jOurs, jBase;
  Times tOurs, tBase, tEd;
  {
    sf::synth::Scene s = benchSceneAt(60, 1, 1);
    s.animate = false;
    s.camera.wobble_mm = 0;
    s.camera.wobble_deg = 0;
    ren.configure(s, W, H);
    RingDetector rd;
    seeded(rd);
    rd.setCamera(&ren.camera());
    const RingDetectorParams p = paramsFor(s, firstPassSpacing);
    rd.setParams(p);
    const int n = quick ? 8 : 40;
    std::map<int, std::vector<cv::Vec3d>> ours, base;
    sf::synth::FrameTruth truth;
    auto ed = cv::ximgproc::createEdgeDrawing();
    for (int f = 0; f < n; ++f) {
      ren.render(f, 0.0, fr, ro);
      truth = fr.truth;
      const double t0 = cpuMs();
      rd.detect(viewOf(fr.bgr), det);
      const double t1 = cpuMs();
      std::vector<cv::Vec3d> bc;
      std::vector<cv::Point2d> bpx;
      baselineCentre(fr.bgr, ren.camera(), s.arm.diameter, s.arm.ring_width, bc, bpx);
      const double t2 = cpuMs();
      // Naive detector timing: full-frame HSV + inRange + contours + fitEllipse on all.
      cv::Mat hsv, m;
      cv::cvtColor(fr.bgr, hsv, cv::COLOR_BGR2HSV);
      cv::inRange(hsv, cv::Scalar(38, 76, 35), cv::Scalar(82, 255, 255), m);
      std::vector<std::vector<cv::Point>> cs;
      cv::findContours(m, cs, cv::RETR_LIST, cv::CHAIN_APPROX_NONE);
      for (auto &c : cs)
        if (c.size() >= 20)
          (void)cv::fitEllipse(c);
      const double t3 = cpuMs();
      cv::Mat gray;
      cv::cvtColor(fr.bgr, gray, cv::COLOR_BGR2GRAY);
      ed->detectEdges(gray);
      std::vector<cv::Vec6d> ells;
      ed->detectEllipses(ells);
      const double t4 = cpuMs();
      tOurs.add(t1 - t0);
      tBase.add(t3 - t2);
      tEd.add(t4 - t3);
      for (const auto &t : truth.rings) {
        if (!t.in_view || t.visible_fraction < 0.4)
          continue;
        if (const RingDetection *d = match(det, t))
          if (d->has_pose)
            ours[t.index].push_back(d->center);
        for (size_t i = 0; i < bpx.size(); ++i)
          if (cv::norm(bpx[i] - t.projected_center) < 15)
            base[t.index].push_back(bc[i]);
      }
    }
    auto jitter = [](const std::vector<cv::Vec3d> &v) {
      cv::Vec3d m(0, 0, 0);
      for (const auto &c : v)
        m += c;
      m *= 1.0 / v.size();
      double s = 0;
      for (const auto &c : v)
        s += std::pow(cv::norm(c - m), 2);
      return std::sqrt(s / v.size());
    };
    for (auto &kv : ours)
      if (kv.second.size() >= 3)
        jOurs.push_back(jitter(kv.second));
    for (auto &kv : base)
      if (kv.second.size() >= 3)
        jBase.push_back(jitter(kv.second));
  }

  // ---- E. ring numbers over rendered sequences (one detector each, as in the element): the
  // default armsynthsrc scene (whole arm in view, moving), and a close camera (60-70 mm) that
  // sweeps along the arm so that rings leave the view and come back.
  Numbering numSeq[2];
  NeesStats neesSeq;
  Times tSeq3;      // the default scene: three rings in view
  Times tSeq3Track; // the same frames through a detector without temporal_start (track-edges)
  int trackFound = 0, fullFound = 0, trackPredicted = 0, trackSearched = 0;
  int altFits[2] = {0, 0}, altCarried[2] = {0, 0}, altCarriedSwaps[2] = {0, 0};
  int seqFrames[2] = {0, 0};
  for (int q = 0; q < 2; ++q) {
    sf::synth::Scene s;
    if (q == 1) {
      s = benchSceneAt(65, 2, 1);
      s.camera.wobble_mm = 45; // sweeps from ring 0 to ring 2 and back
      s.camera.wobble_period_s = 6;
    }
    s.seed = 500 + q;
    s.sensor.noise_sigma = 2.0;
    ren.configure(s, W, H);
    RingDetector rd;
    seeded(rd);
    rd.setCamera(&ren.camera());
    const RingDetectorParams p = paramsFor(s, firstPassSpacing);
    rd.setParams(p);
    RingDetector track;
    seeded(track);
    track.setCamera(&ren.camera());
    RingDetectorParams pt = p;
    pt.temporal_start = false; // RANSAC and two sub-pixel passes for every edge, every frame
    track.setParams(pt);
    std::vector<RingDetection> detTrack;
    const int n = quick ? 25 : 150;
    for (int f = 0; f < n; ++f) {
      ren.render(f, 0.04 * f * (quick ? 6 : 1), fr, ro);
      const double t0 = cpuMs();
      rd.detect(viewOf(fr.bgr), det);
      const double t1 = cpuMs();
      int inView = 0;
      for (const auto &t : fr.truth.rings)
        inView += t.in_view && t.visible_fraction >= 0.4;
      if (q == 0 && inView == 3)
        tSeq3.add(t1 - t0);
      if (q == 0) {
        const double t2 = cpuMs();
        track.detect(viewOf(fr.bgr), detTrack);
        const double t3 = cpuMs();
        if (inView == 3)
          tSeq3Track.add(t3 - t2);
        trackPredicted += rd.stats().edges_predicted_start;
        trackSearched += rd.stats().edges_fitted;
        for (int k = 0; k < 2; ++k) {
          const DetectorStats &st = k == 0 ? rd.stats() : track.stats();
          altFits[k] += st.alt_fits;
          altCarried[k] += st.alt_fits_carried;
          altCarriedSwaps[k] += st.carried_swaps;
        }
        for (const auto &t : fr.truth.rings)
          if (t.in_view && t.visible_fraction >= 0.4) {
            fullFound += match(det, t) != nullptr;
            trackFound += match(detTrack, t) != nullptr;
          }
      }
      ++seqFrames[q];
      if (cases) {
        std::printf("seq %d frame %d:", q, f);
        for (const auto &d : det)
          std::printf(" det(%.0f,%.0f)#%d/t%u", d.image_center.x, d.image_center.y, d.index,
                      d.track_id);
        for (const auto &t : fr.truth.rings)
          std::printf(" truth%d(%.0f,%.0f)%s", t.index, t.projected_center.x, t.projected_center.y,
                      t.in_view ? "" : "-out");
        std::printf("\n");
      }
      for (const auto &t : fr.truth.rings)
        if (t.in_view)
          if (const RingDetection *d = match(det, t)) {
            numSeq[q].add(*d, t.index);
            if (q == 0 && d->has_pose)
              neesSeq.add(*d, t.center);
            if (cases && d->index >= 0 && d->index != t.index)
              std::printf("seq %d frame %d: ring %d numbered %d\n", q, f, t.index, d->index);
          }
    }
  }

  // ---- F. cost of the centre covariance: the default scene's frames (rendered first) through
  // two detectors, with and without it, alternately (same frames, same run).
  Times tCovOn, tCovOff;
  size_t covRings = 0;
  {
    sf::synth::Scene s;
    s.seed = 500;
    s.sensor.noise_sigma = 2.0;
    ren.configure(s, W, H);
    std::vector<cv::Mat> frames;
    for (int f = 0; f < (quick ? 10 : 60); ++f) {
      ren.render(f, 0.04 * f, fr, ro);
      frames.push_back(fr.bgr.clone());
    }
    RingDetector on, off;
    seeded(on);
    seeded(off);
    RingDetectorParams p = paramsFor(s, firstPassSpacing);
    on.setCamera(&ren.camera());
    off.setCamera(&ren.camera());
    on.setParams(p);
    p.covariance.enabled = false;
    off.setParams(p);
    std::vector<RingDetection> d2;
    for (const cv::Mat &m : frames) {
      double t0 = cpuMs();
      off.detect(viewOf(m), d2);
      tCovOff.add(cpuMs() - t0);
      t0 = cpuMs();
      on.detect(viewOf(m), det);
      tCovOn.add(cpuMs() - t0);
      covRings += det.size();
    }
  }

  // ---- G. camera formats read in place (DeckLink UYVY, V4L2 NV12 / I420): the default
  // scene's frames converted once (outside the timing), each format through its own detector,
  // in turn on the same frames. Chroma at half resolution changes the edges a little, so each
  // format also reports what it finds and how far off its centres are.
  struct FormatRun {
    const char *name;
    PixelLayout layout;
    Times t;
    int found = 0, expected = 0;
    std::vector<double> err;
  } fmt[4] = {{"BGR", PixelLayout::BGR, {}, 0, 0, {}},
              {"UYVY", PixelLayout::UYVY, {}, 0, 0, {}},
              {"I420", PixelLayout::I420, {}, 0, 0, {}},
              {"NV12", PixelLayout::NV12, {}, 0, 0, {}}};
  {
    sf::synth::Scene s;
    s.seed = 500;
    s.sensor.noise_sigma = 2.0;
    ren.configure(s, W, H);
    RingDetector rds[4];
    for (auto &rd : rds) {
      seeded(rd);
      rd.setCamera(&ren.camera());
      rd.setParams(paramsFor(s, firstPassSpacing));
    }
    std::vector<std::uint8_t> bufs[4];
    for (int f = 0; f < (quick ? 10 : 60); ++f) {
      ren.render(f, 0.04 * f, fr, ro);
      ImageView v[4];
      for (int k = 0; k < 4; ++k)
        v[k] = convertedView(fr.bgr, fmt[k].layout, false, bufs[k]);
      for (int k = 0; k < 4; ++k) {
        const double t0 = cpuMs();
        rds[k].detect(v[k], det);
        fmt[k].t.add(cpuMs() - t0);
        for (const auto &t : fr.truth.rings)
          if (t.in_view && t.visible_fraction >= 0.4) {
            ++fmt[k].expected;
            if (const RingDetection *d = match(det, t)) {
              ++fmt[k].found;
              if (d->has_pose)
                fmt[k].err.push_back(cv::norm(d->center - t.center));
            }
          }
      }
    }
  }

  // ---- report
  std::printf("ringdetect benchmark: synthetic scenes of src/synth (armsynthsrc's renderer), "
              "1920x1080, sensor noise 2 DN, specular highlights, one core\n\n");
  std::printf("| measure | value | goal |\n|---|---|---|\n");
  std::printf("| 3-D centre error RMS, rings at 40-80 mm (n=%zu) | %.3f mm | <= 0.3 mm |\n",
              cAll.size(), rms(cAll));
  for (auto &kv : cErr)
    std::printf("|   at %d-%d mm (n=%zu) | %.3f mm | |\n", kv.first, kv.first + 10,
                kv.second.size(), rms(kv.second));
  std::printf("| normal error RMS, 40-80 mm | %.2f deg | <= 2 deg |\n", rms(nAll));
  for (auto &kv : nErr)
    std::printf("|   at %d-%d mm | %.2f deg | |\n", kv.first, kv.first + 10, rms(kv.second));
  std::printf("| edge-ellipse centre error RMS, half arcs (bands on the arm, n=%zu) | %.3f px | <= "
              "0.3 px |\n",
              eHalf.size(), rms(eHalf));
  {
    std::vector<double> w(eHalfWork);
    w.insert(w.end(), eNoPoseWork.begin(), eNoPoseWork.end());
    std::printf(
        "|   rings at 40-80 mm, the 3-D goal's working distance (n=%zu) | %.3f px (%.3f px, "
        "n=%zu, with the edges of pose-less rings there) | |\n",
        eHalfWork.size(), rms(eHalfWork), rms(w), w.size());
  }
  std::printf("|   rings beyond 80 mm (n=%zu) | %.3f px | |\n", eHalfFar.size(), rms(eHalfFar));
  {
    std::vector<double> all(eHalf);
    all.insert(all.end(), eNoPose.begin(), eNoPose.end());
    std::printf("|   rings reported without a pose (band fit indeterminate), >= 40 %% visible | %d "
                "(their edges %.3f px RMS) | |\n",
                noPose, rms(eNoPose));
    std::printf("|   half arcs with those edges included (n=%zu) | %.3f px | |\n", all.size(),
                rms(all));
  }
  std::printf("| edge-ellipse centre error RMS, full arcs (rendered discs, n=%zu) | %.3f px | <= "
              "0.1 px |\n",
              eFull.size(), rms(eFull));
  int v40 = 0, h40 = 0;
  for (int b = 2; b < 5; ++b) {
    v40 += visBins[b];
    h40 += visHit[b];
  }
  std::printf("| detection rate, rings >= 40 %% visible | %.1f %% (%d/%d) | >= 99 %% |\n",
              100.0 * h40 / std::max(1, v40), h40, v40);
  for (int b = 0; b < 5; ++b)
    std::printf("|   visible %d-%d %% | %.1f %% (%d/%d) | |\n", 20 * b, 20 * b + 20,
                100.0 * visHit[b] / std::max(1, visBins[b]), visHit[b], visBins[b]);
  std::printf("| wrong ring numbers, single scenes (of numbered, matched rings) | %d/%d | 0 |\n",
              numA.wrong, numA.wrong + numA.right);
  std::printf("|   matched rings left unnumbered (one ring in view, nothing pins it) | %d/%d | |\n",
              numA.unnumbered, numA.unnumbered + numA.wrong + numA.right);
  const char *seqName[2] = {"default scene, whole arm in view", "close camera sweeping the arm"};
  for (int q = 0; q < 2; ++q) {
    std::printf("| wrong ring numbers, sequence: %s (%d frames) | %d/%d | 0 |\n", seqName[q],
                seqFrames[q], numSeq[q].wrong, numSeq[q].wrong + numSeq[q].right);
    std::printf("|   matched rings left unnumbered | %d/%d | |\n", numSeq[q].unnumbered,
                numSeq[q].unnumbered + numSeq[q].wrong + numSeq[q].right);
  }
  std::printf("| unmatched detections in the arm scenes | %d in %d frames | 0 |\n", falseInScenes,
              frames);
  std::printf("| false rings on ring-free frames | %d in %d frames | 0 in 1000 |\n", falseRings,
              bgFrames);
  std::printf("| time per ring-free frame, ringdetect (mean) | %.2f ms | |\n",
              bgDetectMs / std::max(1, bgFrames));
  const double jo = rms(jOurs), jb = rms(jBase);
  std::printf("| jitter of the 3-D centre, static scene (ours) | %.4f mm | |\n", jo);
  std::printf("| jitter, baseline cv::fitEllipse on the raw contour | %.4f mm | |\n", jb);
  std::printf("| jitter ratio baseline / ours | %.1fx | >= 5x |\n", jb / jo);
  {
    double m = 0, s2 = 0;
    for (double x : edgeOffset) {
      m += x;
      s2 += x * x;
    }
    std::printf("| edge offset: mean semi-axis error per edge, mean / RMS (n=%zu) | %.3f / %.3f px "
                "| |\n",
                edgeOffset.size(), m / std::max<size_t>(1, edgeOffset.size()),
                std::sqrt(s2 / std::max<size_t>(1, edgeOffset.size())));
  }
  std::printf("\nCentre covariance against the truth (NEES = e^T C^-1 e; consistent: mean 3, 1 %% "
              "beyond 11.34), rings >= 40 %% visible:\n\n");
  std::printf("| set, true distance | n | mean NEES | median NEES | 99 %% NEES | NEES > 11.34 | "
              "median sigma_max (mm) | error RMS (mm) | errors > 3 mm (sigma_max > 1 mm) | "
              "branch-inflated | no covariance |\n|---|---|---|---|---|---|---|---|---|---|---|\n");
  neesA.print("arm scenes");
  neesSeq.print("default scene");
  std::printf("\nCost of the covariance, default scene (%zu frames, %zu rings), thread CPU ms per "
              "frame: without best %.2f median %.2f, with best %.2f median %.2f; difference of "
              "medians %.3f ms per frame, %.1f us per ring (ratio %.3f)\n",
              tCovOn.v.size(), covRings, tCovOff.best(), tCovOff.median(), tCovOn.best(),
              tCovOn.median(), tCovOn.median() - tCovOff.median(),
              1e3 * (tCovOn.mean() - tCovOff.mean()) * tCovOn.v.size() /
                  std::max<size_t>(1, covRings),
              tCovOn.median() / tCovOff.median());
  std::printf("\nTime per 1920x1080 frame, thread CPU time of one core (ms), same run:\n\n");
  std::printf(
      "| detector | frames | best | median | mean | median / naive |\n|---|---|---|---|---|---|\n");
  auto row = [&](const char *name, const Times &t) {
    std::printf("| %s | %zu | %.2f | %.2f | %.2f | %.2f |\n", name, t.v.size(), t.best(),
                t.median(), t.mean(), t.median() / tBase.median());
  };
  row("ringdetect, arm scenes (1-3 rings, 40-80 mm)", tArm);
  row("ringdetect, default scene, 3 rings in view (moving)", tSeq3);
  row("ringdetect track-edges=false (RANSAC every frame), default scene (same frames)", tSeq3Track);
  row("ringdetect, static scene at 60 mm (1 ring, jitter scene)", tOurs);
  row("naive HSV + inRange + contours + fitEllipse", tBase);
  row("EDCircles (ximgproc::EdgeDrawing::detectEllipses)", tEd);
  std::printf("\nCamera formats read in place, default scene (%zu frames, the same frames in "
              "each format, converted before the timing), thread CPU ms per frame:\n\n",
              fmt[0].t.v.size());
  std::printf("| format | best | median | median / BGR | rings >= 40 %% visible found | 3-D "
              "centre error RMS (mm) |\n|---|---|---|---|---|---|\n");
  for (const auto &q : fmt)
    std::printf("| %s | %.2f | %.2f | %.2f | %d/%d | %.3f |\n", q.name, q.t.best(), q.t.median(),
                q.t.median() / fmt[0].t.median(), q.found, q.expected, rms(q.err));
  std::printf("\ntrack-edges (default) on the default scene: %d edges started from the last "
              "frame, %d searched by RANSAC; rings >= 40 %% visible found %d (track-edges=false "
              "%d)\n",
              trackPredicted, trackSearched, fullFound, trackFound);
  std::printf("\nOther-branch band fits on the default scene (alt_refit_frames %d): default "
              "detector %d fitted, %d carried from last frame (%d branch swaps of carried "
              "rings); track-edges=false %d fitted, %d carried (%d swaps)\n",
              RingDetectorParams().alt_refit_frames, altFits[0], altCarried[0], altCarriedSwaps[0],
              altFits[1], altCarried[1], altCarriedSwaps[1]);
  std::printf("\nGoal: <= 3 ms per frame with 3 rings on one core (median, default scene: %.2f "
              "ms; ratio ringdetect / naive %.2f, ringdetect / EDCircles %.2f).\n",
              tSeq3.median(), tSeq3.median() / tBase.median(), tSeq3.median() / tEd.median());
  return 0;
}
