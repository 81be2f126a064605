/* gst-stiffflop
 *
 * SECTION:element-armsynthsrc
 * @title: armsynthsrc
 *
 * Renders a synthetic endoscopic scene of the STIFF-FLOP arm with exact ground truth: a
 * piecewise-constant-curvature arm (1 to 4 segments) with green ring bands at the base and at
 * every segment end, in front of a curved, textured tissue wall with vessels, optionally with a
 * second instrument, lit from the endoscope tip (diffuse + white specular, clipping, vignetting,
 * sensor noise, optional motion blur and lens distortion). The scene moves smoothly (seeded)
 * and can deviate from its commanded shape by a scripted amount (an external force).
 *
 * Every buffer carries a #GstSfTruthMeta: arm mask (GRAY8), optional diffuse-only image,
 * backbone, ring centres/normals and their exact projected edge ellipses, visibility,
 * commanded and actual connector positions, the camera pose, exposure flags and the
 * perturbation. The same scene and seed give bit-identical frames.
 *
 * Side streams (docs/pose-streams.md): the tracker poses (endoscope_locator and base_locator in
 * "tracker") and the commanded connector poses ("connector<i>" in "sf_base"), stamped with the
 * running time of their frame, go to files (JSON Lines, or CSV when the name ends in .csv) and
 * to UDP datagrams, and, in builds with OpenIGTLink, as TRANSFORM messages from servers on
 * 127.0.0.1 (#tracker-igtl-port, #control-igtl-port: Unix time stamps, read them with
 * stamp sender-unix); the tree configuration (static transforms) is written to #tree-location.
 *
 * Scene description: docs/synthetic-scenes.md. Properties that are set explicitly override the
 * scene file.
 *
 * ## Example launch lines
 * |[
 * gst-launch-1.0 armsynthsrc num-buffers=100 ! video/x-raw,width=1920,height=1080 ! metajson
 * location=t.jsonl ! fakesink gst-launch-1.0 armsynthsrc is-live=true instrument=true !
 * videoconvert ! autovideosink gst-launch-1.0 armsynthsrc scene=pipelines/scene-default.json
 * tracker-udp=udp://127.0.0.1:5005 control-udp=udp://127.0.0.1:5006 tree-location=tree.json !
 * fakesink gst-launch-1.0 armsynthsrc exposure-mode=alternate exposure-ratio=4 !
 * video/x-raw,format=UYVY ! fakesink
 * ]|
 * OpenIGTLink (a tracker and a controller server, the tree names igtl://127.0.0.1:18944):
 * |[
 * gst-launch-1.0 armsynthsrc is-live=true tracker-igtl-port=18944 control-igtl-port=18945
 * tree-location=tree.json ! fakesink
 * ]|
 */
#ifdef HAVE_CONFIG_H
#include "config.h"
#endif

#include <cmath>
#include <cstring>
#include <exception>
#include <memory>
#include <string>
#include <vector>

#include <gio/gio.h>
#include <gst/base/gstpushsrc.h>
#include <gst/video/video.h>
#include <gst/stiffflop/stiffflop.h>

#include "armsynthsrc-truth.h"
#include "common/sf-element-util.h"
#include "common/sf-igtl-server.h"
#include "synth/pixel_formats.h"
#include "synth/pose_streams.h"
#include "synth/scene.h"
#include "synth/scene_renderer.h"

GST_DEBUG_CATEGORY_STATIC(gst_arm_synth_src_debug);
#define GST_CAT_DEFAULT gst_arm_synth_src_debug

typedef enum {
  GST_ARM_SYNTH_EXPOSURE_SINGLE = 0,
  GST_ARM_SYNTH_EXPOSURE_ALTERNATE = 1,
} GstArmSynthExposureMode;

#define GST_TYPE_ARM_SYNTH_EXPOSURE_MODE (gst_arm_synth_exposure_mode_get_type())
static GType gst_arm_synth_exposure_mode_get_type(void) {
  static GType type = 0;
  static const GEnumValue values[] = {
      {GST_ARM_SYNTH_EXPOSURE_SINGLE, "Every frame at the exposure property", "single"},
      {GST_ARM_SYNTH_EXPOSURE_ALTERNATE,
       "Even frames long (exposure), odd frames short (exposure / exposure-ratio)", "alternate"},
      {0, NULL, NULL},
  };
  if (g_once_init_enter(&type)) {
    GType t = g_enum_register_static("GstArmSynthExposureMode", values);
    g_once_init_leave(&type, t);
  }
  return type;
}

#define GST_TYPE_ARM_SYNTH_SRC (gst_arm_synth_src_get_type())
G_DECLARE_FINAL_TYPE(GstArmSynthSrc, gst_arm_synth_src, GST, ARM_SYNTH_SRC, GstPushSrc)

enum {
  PROP_0,
  PROP_SCENE,
  PROP_SEED,
  PROP_SEGMENTS,
  PROP_ARM_DIAMETER,
  PROP_RING_WIDTH,
  PROP_CALIBRATION,
  PROP_FOV,
  PROP_EXPOSURE,
  PROP_EXPOSURE_MODE,
  PROP_EXPOSURE_RATIO,
  PROP_NOISE,
  PROP_VIGNETTING,
  PROP_MOTION_BLUR,
  PROP_ANIMATE,
  PROP_INSTRUMENT,
  PROP_PERTURBATION_MM,
  PROP_PERTURBATION_START,
  PROP_PERTURBATION_END,
  PROP_TRUTH_MASK,
  PROP_TRUTH_DIFFUSE,
  PROP_IS_LIVE,
  PROP_TRACKER_LOCATION,
  PROP_CONTROL_LOCATION,
  PROP_TRACKER_UDP,
  PROP_CONTROL_UDP,
  PROP_TREE_LOCATION,
  PROP_LOOP_FRAMES,
  PROP_TRACKER_IGTL_PORT,
  PROP_CONTROL_IGTL_PORT,
  PROP_TRACKER_IGTL_BOUND_PORT,
  PROP_CONTROL_IGTL_BOUND_PORT,
  PROP_LAST
};

#define DEFAULT_SEED 1
#define DEFAULT_SEGMENTS 2
#define DEFAULT_ARM_DIAMETER 14.0
#define DEFAULT_RING_WIDTH 3.0
#define DEFAULT_FOV 70.0
#define DEFAULT_EXPOSURE 1.0
#define DEFAULT_EXPOSURE_MODE GST_ARM_SYNTH_EXPOSURE_SINGLE
#define DEFAULT_EXPOSURE_RATIO 4.0
#define DEFAULT_NOISE 1.5
#define DEFAULT_VIGNETTING 0.35
#define DEFAULT_MOTION_BLUR 1
#define DEFAULT_ANIMATE TRUE
#define DEFAULT_INSTRUMENT FALSE
#define DEFAULT_PERTURBATION_MM 0.0
#define DEFAULT_PERTURBATION_START 1.0
#define DEFAULT_PERTURBATION_END 2.0
#define DEFAULT_TRUTH_MASK TRUE
#define DEFAULT_TRUTH_DIFFUSE FALSE
#define DEFAULT_IS_LIVE FALSE
#define DEFAULT_LOOP_FRAMES 0
#define DEFAULT_IGTL_PORT 0

struct UdpTarget {
  GSocket *socket = nullptr;
  GSocketAddress *address = nullptr;
  void close() {
    g_clear_object(&socket);
    g_clear_object(&address);
  }
};

/* One pre-rendered frame of the loop mode: the output bytes and everything for the truth. */
struct CachedFrame {
  std::vector<guint8> bytes;
  sf::synth::FrameTruth truth;
  cv::Mat mask, diffuse;
};

struct SynthImpl {
  std::vector<CachedFrame> cache;
  sf::synth::Scene scene;
  sf::synth::SceneRenderer renderer;
  sf::synth::RenderedFrame frame;
  cv::Mat converted_diffuse;
  sf::synth::PoseFileWriter tracker_file, control_file;
  UdpTarget tracker_udp, control_udp;
#if HAVE_IGTL
  /* control_igtl is null when it shares the tracker's port (one server, both streams) */
  std::unique_ptr<sf::IgtlPoseServer> tracker_igtl, control_igtl;
  std::vector<sf::IgtlTransform> igtl_batch;
  bool igtl_shared = false; /* control samples go through tracker_igtl */
#endif
  GstBufferPool *mask_pool = nullptr;
  GstVideoInfo mask_info;
  bool configured = false;
};

struct _GstArmSynthSrc {
  GstPushSrc parent;

  /* properties (object lock) */
  gchar *scene_path;
  guint seed;
  gint segments;
  gdouble arm_diameter;
  gdouble ring_width;
  gchar *calibration;
  gdouble fov;
  gdouble exposure;
  GstArmSynthExposureMode exposure_mode;
  gdouble exposure_ratio;
  gdouble noise;
  gdouble vignetting;
  gint motion_blur;
  gboolean animate;
  gboolean instrument;
  gdouble perturbation_mm, perturbation_start, perturbation_end;
  gboolean truth_mask, truth_diffuse;
  gboolean is_live;
  guint loop_frames;
  gchar *tracker_location, *control_location, *tracker_udp, *control_udp, *tree_location;
  gint tracker_igtl_port, control_igtl_port;             /* 0 off, -1 any free port */
  gint tracker_igtl_bound_port, control_igtl_bound_port; /* -1 when not serving */
  guint64 explicitly_set; /* bit per PROP_ id: overrides the scene file */

  /* streaming state */
  GstVideoInfo info;
  guint64 n_frames;
  GstClockTime live_offset; /* running time of frame 0 in live mode */
  GstClockID clock_id;      /* pending live wait (object lock) */
  gboolean flushing;
  SynthImpl *impl;
};

G_DEFINE_TYPE_WITH_CODE(GstArmSynthSrc, gst_arm_synth_src, GST_TYPE_PUSH_SRC,
                        GST_DEBUG_CATEGORY_INIT(gst_arm_synth_src_debug, "armsynthsrc", 0,
                                                "stiffflop synthetic endoscopic scene source"));
GST_ELEMENT_REGISTER_DEFINE(armsynthsrc, "armsynthsrc", GST_RANK_NONE, GST_TYPE_ARM_SYNTH_SRC);

#define SYNTH_FORMATS "{ BGRx, RGBx, BGR, RGB, UYVY }"
static GstStaticPadTemplate src_template = GST_STATIC_PAD_TEMPLATE(
    "src", GST_PAD_SRC, GST_PAD_ALWAYS, GST_STATIC_CAPS(GST_VIDEO_CAPS_MAKE(SYNTH_FORMATS)));

static bool is_set(GstArmSynthSrc *self, guint prop) {
  return (self->explicitly_set >> prop) & 1;
}

static void gst_arm_synth_src_set_property(GObject *object, guint prop_id, const GValue *value,
                                           GParamSpec *pspec) {
  GstArmSynthSrc *self = GST_ARM_SYNTH_SRC(object);
  GST_OBJECT_LOCK(self);
  self->explicitly_set |= (guint64)1 << prop_id;
  switch (prop_id) {
  case PROP_SCENE:
    g_free(self->scene_path);
    self->scene_path = g_value_dup_string(value);
    break;
  case PROP_SEED:
    self->seed = g_value_get_uint(value);
    break;
  case PROP_SEGMENTS:
    self->segments = g_value_get_int(value);
    break;
  case PROP_ARM_DIAMETER:
    self->arm_diameter = g_value_get_double(value);
    break;
  case PROP_RING_WIDTH:
    self->ring_width = g_value_get_double(value);
    break;
  case PROP_CALIBRATION:
    g_free(self->calibration);
    self->calibration = g_value_dup_string(value);
    break;
  case PROP_FOV:
    self->fov = g_value_get_double(value);
    break;
  case PROP_EXPOSURE:
    self->exposure = g_value_get_double(value);
    break;
  case PROP_EXPOSURE_MODE:
    self->exposure_mode = (GstArmSynthExposureMode)g_value_get_enum(value);
    break;
  case PROP_EXPOSURE_RATIO:
    self->exposure_ratio = g_value_get_double(value);
    break;
  case PROP_NOISE:
    self->noise = g_value_get_double(value);
    break;
  case PROP_VIGNETTING:
    self->vignetting = g_value_get_double(value);
    break;
  case PROP_MOTION_BLUR:
    self->motion_blur = g_value_get_int(value);
    break;
  case PROP_ANIMATE:
    self->animate = g_value_get_boolean(value);
    break;
  case PROP_INSTRUMENT:
    self->instrument = g_value_get_boolean(value);
    break;
  case PROP_PERTURBATION_MM:
    self->perturbation_mm = g_value_get_double(value);
    break;
  case PROP_PERTURBATION_START:
    self->perturbation_start = g_value_get_double(value);
    break;
  case PROP_PERTURBATION_END:
    self->perturbation_end = g_value_get_double(value);
    break;
  case PROP_TRUTH_MASK:
    self->truth_mask = g_value_get_boolean(value);
    break;
  case PROP_TRUTH_DIFFUSE:
    self->truth_diffuse = g_value_get_boolean(value);
    break;
  case PROP_IS_LIVE:
    self->is_live = g_value_get_boolean(value);
    break;
  case PROP_TRACKER_LOCATION:
    g_free(self->tracker_location);
    self->tracker_location = g_value_dup_string(value);
    break;
  case PROP_CONTROL_LOCATION:
    g_free(self->control_location);
    self->control_location = g_value_dup_string(value);
    break;
  case PROP_TRACKER_UDP:
    g_free(self->tracker_udp);
    self->tracker_udp = g_value_dup_string(value);
    break;
  case PROP_CONTROL_UDP:
    g_free(self->control_udp);
    self->control_udp = g_value_dup_string(value);
    break;
  case PROP_TRACKER_IGTL_PORT:
    self->tracker_igtl_port = g_value_get_int(value);
    break;
  case PROP_CONTROL_IGTL_PORT:
    self->control_igtl_port = g_value_get_int(value);
    break;
  case PROP_LOOP_FRAMES:
    self->loop_frames = g_value_get_uint(value);
    break;
  case PROP_TREE_LOCATION:
    g_free(self->tree_location);
    self->tree_location = g_value_dup_string(value);
    break;
  default:
    GST_OBJECT_UNLOCK(self);
    G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec);
    return;
  }
  const gboolean live = self->is_live;
  GST_OBJECT_UNLOCK(self);
  if (prop_id == PROP_IS_LIVE)
    gst_base_src_set_live(GST_BASE_SRC(self), live);
}

static void gst_arm_synth_src_get_property(GObject *object, guint prop_id, GValue *value,
                                           GParamSpec *pspec) {
  GstArmSynthSrc *self = GST_ARM_SYNTH_SRC(object);
  GST_OBJECT_LOCK(self);
  switch (prop_id) {
  case PROP_SCENE:
    g_value_set_string(value, self->scene_path);
    break;
  case PROP_SEED:
    g_value_set_uint(value, self->seed);
    break;
  case PROP_SEGMENTS:
    g_value_set_int(value, self->segments);
    break;
  case PROP_ARM_DIAMETER:
    g_value_set_double(value, self->arm_diameter);
    break;
  case PROP_RING_WIDTH:
    g_value_set_double(value, self->ring_width);
    break;
  case PROP_CALIBRATION:
    g_value_set_string(value, self->calibration);
    break;
  case PROP_FOV:
    g_value_set_double(value, self->fov);
    break;
  case PROP_EXPOSURE:
    g_value_set_double(value, self->exposure);
    break;
  case PROP_EXPOSURE_MODE:
    g_value_set_enum(value, self->exposure_mode);
    break;
  case PROP_EXPOSURE_RATIO:
    g_value_set_double(value, self->exposure_ratio);
    break;
  case PROP_NOISE:
    g_value_set_double(value, self->noise);
    break;
  case PROP_VIGNETTING:
    g_value_set_double(value, self->vignetting);
    break;
  case PROP_MOTION_BLUR:
    g_value_set_int(value, self->motion_blur);
    break;
  case PROP_ANIMATE:
    g_value_set_boolean(value, self->animate);
    break;
  case PROP_INSTRUMENT:
    g_value_set_boolean(value, self->instrument);
    break;
  case PROP_PERTURBATION_MM:
    g_value_set_double(value, self->perturbation_mm);
    break;
  case PROP_PERTURBATION_START:
    g_value_set_double(value, self->perturbation_start);
    break;
  case PROP_PERTURBATION_END:
    g_value_set_double(value, self->perturbation_end);
    break;
  case PROP_TRUTH_MASK:
    g_value_set_boolean(value, self->truth_mask);
    break;
  case PROP_TRUTH_DIFFUSE:
    g_value_set_boolean(value, self->truth_diffuse);
    break;
  case PROP_IS_LIVE:
    g_value_set_boolean(value, self->is_live);
    break;
  case PROP_TRACKER_LOCATION:
    g_value_set_string(value, self->tracker_location);
    break;
  case PROP_CONTROL_LOCATION:
    g_value_set_string(value, self->control_location);
    break;
  case PROP_TRACKER_UDP:
    g_value_set_string(value, self->tracker_udp);
    break;
  case PROP_CONTROL_UDP:
    g_value_set_string(value, self->control_udp);
    break;
  case PROP_TRACKER_IGTL_PORT:
    g_value_set_int(value, self->tracker_igtl_port);
    break;
  case PROP_CONTROL_IGTL_PORT:
    g_value_set_int(value, self->control_igtl_port);
    break;
  case PROP_TRACKER_IGTL_BOUND_PORT:
    g_value_set_int(value, self->tracker_igtl_bound_port);
    break;
  case PROP_CONTROL_IGTL_BOUND_PORT:
    g_value_set_int(value, self->control_igtl_bound_port);
    break;
  case PROP_LOOP_FRAMES:
    g_value_set_uint(value, self->loop_frames);
    break;
  case PROP_TREE_LOCATION:
    g_value_set_string(value, self->tree_location);
    break;
  default:
    G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec);
    break;
  }
  GST_OBJECT_UNLOCK(self);
}

/* Builds the scene: the file (or the default scene), then every explicitly set property.
 * Called with the object lock held; throws std::runtime_error naming the field. */
static sf::synth::Scene build_scene(GstArmSynthSrc *self) {
  sf::synth::Scene s;
  if (self->scene_path && *self->scene_path)
    s = sf::synth::loadScene(self->scene_path);
  if (is_set(self, PROP_SEED) || !(self->scene_path && *self->scene_path))
    s.seed = self->seed;
  if (is_set(self, PROP_SEGMENTS))
    s.setSegmentCount(self->segments);
  if (is_set(self, PROP_ARM_DIAMETER))
    s.arm.diameter = self->arm_diameter;
  if (is_set(self, PROP_RING_WIDTH))
    s.arm.ring_width = self->ring_width;
  if (is_set(self, PROP_CALIBRATION))
    s.camera.calibration = self->calibration ? self->calibration : "";
  if (is_set(self, PROP_FOV))
    s.camera.hfov_deg = self->fov;
  if (is_set(self, PROP_EXPOSURE))
    s.sensor.exposure = self->exposure;
  if (is_set(self, PROP_EXPOSURE_MODE))
    s.sensor.alternate = self->exposure_mode == GST_ARM_SYNTH_EXPOSURE_ALTERNATE;
  if (is_set(self, PROP_EXPOSURE_RATIO))
    s.sensor.exposure_ratio = self->exposure_ratio;
  if (is_set(self, PROP_NOISE))
    s.sensor.noise_sigma = self->noise;
  if (is_set(self, PROP_VIGNETTING))
    s.light.vignetting = self->vignetting;
  if (is_set(self, PROP_MOTION_BLUR))
    s.sensor.motion_blur = self->motion_blur;
  if (is_set(self, PROP_ANIMATE))
    s.animate = self->animate;
  if (is_set(self, PROP_INSTRUMENT))
    s.instrument.enabled = self->instrument;
  if (self->perturbation_mm > 0) {
    sf::synth::Perturbation p;
    p.start_s = self->perturbation_start;
    p.end_s = std::max(self->perturbation_start, self->perturbation_end);
    p.amount_mm = self->perturbation_mm;
    s.perturbations.push_back(p);
  }
  sf::synth::validateScene(s, self->scene_path && *self->scene_path ? self->scene_path
                                                                    : "armsynthsrc properties");
  return s;
}

static bool open_udp(const gchar *uri, UdpTarget *t, std::string *err) {
  if (!uri || !*uri)
    return true;
  if (!g_str_has_prefix(uri, "udp://")) {
    *err = std::string("\"") + uri + "\" is not a udp://HOST:PORT address";
    return false;
  }
  const gchar *hp = uri + 6;
  const gchar *colon = strrchr(hp, ':');
  gchar *end = NULL;
  const long port = colon ? strtol(colon + 1, &end, 10) : -1;
  if (!colon || colon == hp || port <= 0 || port > 65535 || (end && *end)) {
    *err = std::string("\"") + uri + "\" has no valid HOST:PORT";
    return false;
  }
  gchar *host = g_strndup(hp, colon - hp);
  GInetAddress *addr = g_inet_address_new_from_string(host);
  if (!addr && g_str_equal(host, "localhost"))
    addr = g_inet_address_new_loopback(G_SOCKET_FAMILY_IPV4);
  g_free(host);
  if (!addr) {
    *err = std::string("\"") + uri + "\": the host must be a numeric address such as 127.0.0.1";
    return false;
  }
  GError *e = NULL;
  t->socket = g_socket_new(g_inet_address_get_family(addr), G_SOCKET_TYPE_DATAGRAM,
                           G_SOCKET_PROTOCOL_UDP, &e);
  if (!t->socket) {
    *err = std::string("cannot create a UDP socket: ") + e->message;
    g_error_free(e);
    g_object_unref(addr);
    return false;
  }
  g_socket_set_blocking(t->socket, FALSE);
  t->address = g_inet_socket_address_new(addr, (guint16)port);
  g_object_unref(addr);
  return true;
}

static void send_udp(GstArmSynthSrc *self, UdpTarget *t, const std::string &payload) {
  if (!t->socket)
    return;
  GError *e = NULL;
  if (g_socket_send_to(t->socket, t->address, payload.data(), payload.size(), NULL, &e) < 0) {
    /* Nobody listening or a full socket buffer: a datagram is lost, as on a real network. */
    GST_LOG_OBJECT(self, "UDP send failed: %s", e->message);
    g_error_free(e);
  }
}

#if HAVE_IGTL
/* OpenIGTLink stamps are Unix times: map the frame's running time through the pipeline clock
 * now and the real-time clock now, so that a client stamping "sender-unix" recovers the running
 * time (docs/pose-streams.md). Without a clock the samples are stamped "now". */
static double unix_time_of(GstArmSynthSrc *self, double running_time_s) {
  const double now_unix = g_get_real_time() * 1e-6;
  GstClock *clock = gst_element_get_clock(GST_ELEMENT(self));
  if (!clock)
    return now_unix;
  const GstClockTime now = gst_clock_get_time(clock);
  const GstClockTime base = gst_element_get_base_time(GST_ELEMENT(self));
  gst_object_unref(clock);
  if (!GST_CLOCK_TIME_IS_VALID(now) || !GST_CLOCK_TIME_IS_VALID(base))
    return now_unix;
  return now_unix + running_time_s - ((double)now - (double)base) / GST_SECOND;
}

static void to_igtl(const std::vector<sf::synth::PoseSample> &in, double unix_time,
                    std::vector<sf::IgtlTransform> *out) {
  for (const sf::synth::PoseSample &p : in) {
    /* TRANSFORM has no validity flag: an invalid pose is left out, as a tracker drops a tool
     * it cannot see (the consumer sees a gap). */
    if (!p.valid)
      continue;
    out->emplace_back();
    sf::IgtlTransform &t = out->back();
    t.device = p.name;
    const cv::Matx44d m = p.pose.matrix();
    for (int i = 0; i < 16; ++i)
      t.matrix[i] = m.val[i];
    t.unix_time = unix_time;
  }
}

static void send_igtl(GstArmSynthSrc *self, SynthImpl *impl,
                      const std::vector<sf::synth::PoseSample> &tracker,
                      const std::vector<sf::synth::PoseSample> &control, double rt) {
  const double unix_time = unix_time_of(self, rt);
  std::vector<sf::IgtlTransform> &b = impl->igtl_batch;
  b.clear();
  if (impl->tracker_igtl) {
    to_igtl(tracker, unix_time, &b);
    if (impl->igtl_shared)
      to_igtl(control, unix_time, &b); /* one server for both streams */
    if (const guint d = impl->tracker_igtl->send(b))
      GST_DEBUG_OBJECT(self, "OpenIGTLink tracker: frame dropped for %u slow client(s)", d);
  }
  if (impl->control_igtl) {
    b.clear();
    to_igtl(control, unix_time, &b);
    if (const guint d = impl->control_igtl->send(b))
      GST_DEBUG_OBJECT(self, "OpenIGTLink control: frame dropped for %u slow client(s)", d);
  }
}
#endif

static gboolean gst_arm_synth_src_start(GstBaseSrc *src) {
  GstArmSynthSrc *self = GST_ARM_SYNTH_SRC(src);
  SynthImpl *impl = new SynthImpl();
  std::string err, where;
  GST_OBJECT_LOCK(self);
  try {
    impl->scene = build_scene(self);
  } catch (const std::exception &e) {
    err = e.what();
  }
  gchar *tracker_loc = g_strdup(self->tracker_location);
  gchar *control_loc = g_strdup(self->control_location);
  gchar *tracker_udp = g_strdup(self->tracker_udp);
  gchar *control_udp = g_strdup(self->control_udp);
  gchar *tree_loc = g_strdup(self->tree_location);
  const gint tracker_igtl_port = self->tracker_igtl_port;
  const gint control_igtl_port = self->control_igtl_port;
  GST_OBJECT_UNLOCK(self);

  gboolean ok = err.empty();
  if (!ok) {
    GST_ELEMENT_ERROR(self, RESOURCE, SETTINGS, ("Invalid scene: %s", err.c_str()), (NULL));
  }
  try {
    if (ok && tracker_loc && *tracker_loc)
      impl->tracker_file.open(tracker_loc);
    if (ok && control_loc && *control_loc)
      impl->control_file.open(control_loc);
  } catch (const std::exception &e) {
    GST_ELEMENT_ERROR(self, RESOURCE, OPEN_WRITE, ("%s", e.what()), (NULL));
    ok = FALSE;
  }
  if (ok && (!open_udp(tracker_udp, &impl->tracker_udp, &err) ||
             !open_udp(control_udp, &impl->control_udp, &err))) {
    GST_ELEMENT_ERROR(self, RESOURCE, SETTINGS,
                      ("Invalid UDP side-stream address: %s", err.c_str()), (NULL));
    ok = FALSE;
  }
#if HAVE_IGTL
  /* OpenIGTLink servers: -1 asks the system for a free port; the same port for both streams
   * means one server sending both (as one tracking server would). */
  gint tracker_bound = -1, control_bound = -1;
  auto serve = [&](gint port, const char *what, std::unique_ptr<sf::IgtlPoseServer> *out) {
    *out = std::make_unique<sf::IgtlPoseServer>();
    if ((*out)->start(port < 0 ? 0 : port, &err))
      return true;
    GST_ELEMENT_ERROR(
        self, RESOURCE, OPEN_READ_WRITE,
        ("Could not start the OpenIGTLink %s server: %s", what, err.c_str()),
        ("%s-igtl-port=%d; choose another port, or -1 for any free port", what, port));
    out->reset();
    return false;
  };
  if (ok && tracker_igtl_port != 0) {
    ok = serve(tracker_igtl_port, "tracker", &impl->tracker_igtl);
    if (ok)
      tracker_bound = impl->tracker_igtl->port();
  }
  if (ok && control_igtl_port != 0) {
    if (control_igtl_port > 0 && control_igtl_port == tracker_igtl_port) {
      control_bound = tracker_bound;
      impl->igtl_shared = true;
    } else {
      ok = serve(control_igtl_port, "control", &impl->control_igtl);
      if (ok)
        control_bound = impl->control_igtl->port();
    }
  }
  GST_OBJECT_LOCK(self);
  self->tracker_igtl_bound_port = ok ? tracker_bound : -1;
  self->control_igtl_bound_port = ok ? control_bound : -1;
  GST_OBJECT_UNLOCK(self);
#else
  if (tracker_igtl_port != 0 || control_igtl_port != 0)
    GST_WARNING_OBJECT(self, "built without OpenIGTLink: *-igtl-port ignored");
#endif
  if (ok && tree_loc && *tree_loc) {
    /* The tracker stream drives both moving links; name the file when there is one. */
    std::string source;
    if (tracker_loc && *tracker_loc) {
      gchar *abs = g_canonicalize_filename(tracker_loc, NULL);
      gchar *uri = g_filename_to_uri(abs, NULL, NULL);
      source = uri ? uri : "";
      g_free(uri);
      g_free(abs);
    } else if (tracker_udp && *tracker_udp) {
      source = tracker_udp;
    }
    std::string stamp;
#if HAVE_IGTL
    if (source.empty() && impl->tracker_igtl) {
      /* Unix time stamps that map back to the frames' running times (see unix_time_of()) */
      source = "igtl://127.0.0.1:" + std::to_string(impl->tracker_igtl->port());
      stamp = "sender-unix";
    }
#endif
    const std::string json = sf::synth::treeConfigJson(impl->scene, source, source, stamp);
    GError *e = NULL;
    if (!g_file_set_contents(tree_loc, json.c_str(), (gssize)json.size(), &e)) {
      GST_ELEMENT_ERROR(self, RESOURCE, OPEN_WRITE,
                        ("Could not write the tree configuration "
                         "\"%s\": %s",
                         tree_loc, e->message),
                        (NULL));
      g_error_free(e);
      ok = FALSE;
    }
  }
  g_free(tracker_loc);
  g_free(control_loc);
  g_free(tracker_udp);
  g_free(control_udp);
  g_free(tree_loc);
  if (!ok) {
    impl->tracker_udp.close();
    impl->control_udp.close();
    delete impl;
    return FALSE;
  }
  GST_OBJECT_LOCK(self);
  self->impl = impl;
  self->n_frames = 0;
  self->live_offset = GST_CLOCK_TIME_NONE;
  GST_OBJECT_UNLOCK(self);
  return TRUE;
}

static gboolean gst_arm_synth_src_stop(GstBaseSrc *src) {
  GstArmSynthSrc *self = GST_ARM_SYNTH_SRC(src);
  GST_OBJECT_LOCK(self);
  SynthImpl *impl = self->impl;
  self->impl = NULL;
  self->tracker_igtl_bound_port = -1;
  self->control_igtl_bound_port = -1;
  GST_OBJECT_UNLOCK(self);
  if (impl) {
#if HAVE_IGTL
    /* joins the accept threads and closes every client */
    impl->tracker_igtl.reset();
    impl->control_igtl.reset();
#endif
    impl->tracker_file.close();
    impl->control_file.close();
    impl->tracker_udp.close();
    impl->control_udp.close();
    if (impl->mask_pool) {
      gst_buffer_pool_set_active(impl->mask_pool, FALSE);
      gst_object_unref(impl->mask_pool);
    }
    delete impl;
  }
  return TRUE;
}

static GstCaps *gst_arm_synth_src_fixate(GstBaseSrc *src, GstCaps *caps) {
  caps = gst_caps_make_writable(caps);
  caps = gst_caps_truncate(caps);
  GstStructure *s = gst_caps_get_structure(caps, 0);
  gst_structure_fixate_field_nearest_int(s, "width", 1280);
  gst_structure_fixate_field_nearest_int(s, "height", 720);
  gst_structure_fixate_field_nearest_fraction(s, "framerate", 50, 1);
  if (gst_structure_has_field(s, "pixel-aspect-ratio"))
    gst_structure_fixate_field_nearest_fraction(s, "pixel-aspect-ratio", 1, 1);
  gst_structure_fixate_field(s, "format");
  return GST_BASE_SRC_CLASS(gst_arm_synth_src_parent_class)->fixate(src, caps);
}

static gboolean gst_arm_synth_src_set_caps(GstBaseSrc *src, GstCaps *caps) {
  GstArmSynthSrc *self = GST_ARM_SYNTH_SRC(src);
  GstVideoInfo info;
  if (!gst_video_info_from_caps(&info, caps) || GST_VIDEO_INFO_FPS_N(&info) <= 0) {
    GST_ELEMENT_ERROR(self, CORE, NEGOTIATION,
                      ("Cannot produce these caps (a fixed frame rate "
                       "above 0 is needed)."),
                      ("caps: %" GST_PTR_FORMAT, caps));
    return FALSE;
  }
  SynthImpl *impl = self->impl;
  if (!impl)
    return FALSE;
  std::string err;
  try {
    impl->renderer.configure(impl->scene, GST_VIDEO_INFO_WIDTH(&info),
                             GST_VIDEO_INFO_HEIGHT(&info));
  } catch (const std::exception &e) {
    err = e.what();
  }
  if (!err.empty()) {
    GST_ELEMENT_ERROR(self, RESOURCE, SETTINGS,
                      ("Cannot render the scene at %dx%d: %s", GST_VIDEO_INFO_WIDTH(&info),
                       GST_VIDEO_INFO_HEIGHT(&info), err.c_str()),
                      (NULL));
    return FALSE;
  }
  /* A small pool for the truth masks (GRAY8, default strides, with a video meta). */
  if (impl->mask_pool) {
    gst_buffer_pool_set_active(impl->mask_pool, FALSE);
    gst_object_unref(impl->mask_pool);
  }
  gst_video_info_set_format(&impl->mask_info, GST_VIDEO_FORMAT_GRAY8, GST_VIDEO_INFO_WIDTH(&info),
                            GST_VIDEO_INFO_HEIGHT(&info));
  impl->mask_pool = gst_buffer_pool_new();
  GstStructure *config = gst_buffer_pool_get_config(impl->mask_pool);
  gst_buffer_pool_config_set_params(config, NULL, (guint)impl->mask_info.size, 2, 0);
  gst_buffer_pool_set_config(impl->mask_pool, config);
  gst_buffer_pool_set_active(impl->mask_pool, TRUE);
  impl->configured = true;
  GST_OBJECT_LOCK(self);
  self->info = info;
  GST_OBJECT_UNLOCK(self);
  gst_base_src_set_blocksize(src, (guint)GST_VIDEO_INFO_SIZE(&info));
  return TRUE;
}

static sf::synth::PixelFormat pixel_format(GstVideoFormat f) {
  switch (f) {
  case GST_VIDEO_FORMAT_RGB:
    return sf::synth::PixelFormat::RGB;
  case GST_VIDEO_FORMAT_BGRx:
    return sf::synth::PixelFormat::BGRx;
  case GST_VIDEO_FORMAT_RGBx:
    return sf::synth::PixelFormat::RGBx;
  case GST_VIDEO_FORMAT_UYVY:
    return sf::synth::PixelFormat::UYVY;
  default:
    return sf::synth::PixelFormat::BGR;
  }
}

static void convert_into(const cv::Mat &bgr, GstVideoFrame *frame) {
  cv::Mat dst = sf::frameMat(frame);
  double kr = 0.2126, kb = 0.0722;
  const GstVideoColorimetry *c = &GST_VIDEO_INFO_COLORIMETRY(&frame->info);
  if (GST_VIDEO_FORMAT_INFO_IS_YUV(frame->info.finfo))
    gst_video_color_matrix_get_Kr_Kb(c->matrix, &kr, &kb);
  sf::synth::convertBgr(bgr, dst, pixel_format(GST_VIDEO_FRAME_FORMAT(frame)), kr, kb,
                        c->range == GST_VIDEO_COLOR_RANGE_0_255);
}

/* Live mode paces frames itself (see wait_live()), so that every frame's time stamp is known
 * when its side-stream samples are written: base-class syncing would add its start-up offset to
 * the time stamps after fill(). */
static gboolean gst_arm_synth_src_unlock(GstBaseSrc *src) {
  GstArmSynthSrc *self = GST_ARM_SYNTH_SRC(src);
  GST_OBJECT_LOCK(self);
  self->flushing = TRUE;
  if (self->clock_id)
    gst_clock_id_unschedule(self->clock_id);
  GST_OBJECT_UNLOCK(self);
  return TRUE;
}

static gboolean gst_arm_synth_src_unlock_stop(GstBaseSrc *src) {
  GstArmSynthSrc *self = GST_ARM_SYNTH_SRC(src);
  GST_OBJECT_LOCK(self);
  self->flushing = FALSE;
  GST_OBJECT_UNLOCK(self);
  return TRUE;
}

/* Live: the running time of frame 0 is the clock's running time when it is made; frame n is
 * delivered when its exposure has ended (like a camera), i.e. at PTS + duration. */
static GstFlowReturn wait_live(GstArmSynthSrc *self, guint64 n, GstClockTime frame_time,
                               GstClockTime dur, GstClockTime *pts) {
  GstClock *clock = gst_element_get_clock(GST_ELEMENT(self));
  if (!clock) {
    *pts = frame_time;
    return GST_FLOW_OK;
  }
  const GstClockTime base = gst_element_get_base_time(GST_ELEMENT(self));
  GST_OBJECT_LOCK(self);
  if (n == 0 || !GST_CLOCK_TIME_IS_VALID(self->live_offset)) {
    const GstClockTime now = gst_clock_get_time(clock);
    self->live_offset = now > base ? now - base : 0;
  }
  *pts = self->live_offset + frame_time;
  if (self->flushing) {
    GST_OBJECT_UNLOCK(self);
    gst_object_unref(clock);
    return GST_FLOW_FLUSHING;
  }
  GstClockID id = gst_clock_new_single_shot_id(clock, base + *pts + dur);
  self->clock_id = id;
  GST_OBJECT_UNLOCK(self);
  const GstClockReturn r = gst_clock_id_wait(id, NULL);
  GST_OBJECT_LOCK(self);
  self->clock_id = NULL;
  GST_OBJECT_UNLOCK(self);
  gst_clock_id_unref(id);
  gst_object_unref(clock);
  return r == GST_CLOCK_UNSCHEDULED ? GST_FLOW_FLUSHING : GST_FLOW_OK;
}

static gboolean gst_arm_synth_src_query(GstBaseSrc *src, GstQuery *query) {
  GstArmSynthSrc *self = GST_ARM_SYNTH_SRC(src);
  if (GST_QUERY_TYPE(query) == GST_QUERY_LATENCY && gst_base_src_is_live(src)) {
    GST_OBJECT_LOCK(self);
    const gint n = GST_VIDEO_INFO_FPS_N(&self->info), d = GST_VIDEO_INFO_FPS_D(&self->info);
    GST_OBJECT_UNLOCK(self);
    if (n <= 0)
      return FALSE;
    const GstClockTime lat = gst_util_uint64_scale(GST_SECOND, d, n);
    gst_query_set_latency(query, TRUE, lat, lat);
    return TRUE;
  }
  return GST_BASE_SRC_CLASS(gst_arm_synth_src_parent_class)->query(src, query);
}

static GstFlowReturn gst_arm_synth_src_fill(GstPushSrc *psrc, GstBuffer *buffer) {
  GstArmSynthSrc *self = GST_ARM_SYNTH_SRC(psrc);
  GST_OBJECT_LOCK(self);
  SynthImpl *impl = self->impl;
  const GstVideoInfo info = self->info;
  const guint64 n = self->n_frames++;
  const gboolean want_mask = self->truth_mask, want_diffuse = self->truth_diffuse;
  const gdouble exposure = self->exposure;
  const bool exposure_set = is_set(self, PROP_EXPOSURE);
  const guint loop = self->loop_frames;
  GST_OBJECT_UNLOCK(self);
  if (!impl || !impl->configured) {
    GST_ELEMENT_ERROR(self, CORE, NEGOTIATION, ("No caps were negotiated."), (NULL));
    return GST_FLOW_NOT_NEGOTIATED;
  }
  const gint fn = GST_VIDEO_INFO_FPS_N(&info), fd = GST_VIDEO_INFO_FPS_D(&info);
  const GstClockTime ft = gst_util_uint64_scale(n * GST_SECOND, fd, fn);
  const GstClockTime dur = gst_util_uint64_scale((n + 1) * GST_SECOND, fd, fn) - ft;
  GstClockTime pts = ft;
  /* Loop mode repeats the first `loop` frames of the scene (rendered once, then copied). */
  const guint64 idx = loop ? n % loop : n;
  const double t = (double)idx * fd / fn; /* scene time: independent of the clock */
  const bool cached = loop && idx < impl->cache.size();

  GstVideoFrame frame;
  if (!gst_video_frame_map(&frame, &info, buffer, GST_MAP_WRITE)) {
    GST_ELEMENT_ERROR(self, RESOURCE, WRITE, ("Could not map the output buffer."), (NULL));
    return GST_FLOW_ERROR;
  }
  std::string err;
  if (cached) {
    const CachedFrame &c = impl->cache[idx];
    gst_video_frame_unmap(&frame);
    gst_buffer_fill(buffer, 0, c.bytes.data(), c.bytes.size());
    impl->frame.truth = c.truth;
    impl->frame.truth.frame_number = n;
    impl->frame.mask = c.mask;
    impl->frame.diffuse = c.diffuse;
  } else
    try {
      /* exposure is changeable while playing: it goes into the scene before each frame */
      if (exposure_set && impl->scene.sensor.exposure != exposure) {
        impl->scene.sensor.exposure = exposure;
        impl->renderer.setExposure(exposure);
      }
      sf::synth::RenderOptions opt;
      opt.mask = want_mask;
      opt.diffuse = want_diffuse;
      opt.frame_duration_s = (double)fd / fn;
      impl->renderer.render(idx, t, impl->frame, opt);
      convert_into(impl->frame.bgr, &frame);
      impl->frame.truth.frame_number = n;
    } catch (const std::exception &e) {
      err = e.what();
    }
  if (!cached)
    gst_video_frame_unmap(&frame);
  if (err.empty() && loop && !cached && idx == impl->cache.size()) {
    CachedFrame c;
    c.bytes.resize(gst_buffer_get_size(buffer));
    gst_buffer_extract(buffer, 0, c.bytes.data(), c.bytes.size());
    c.truth = impl->frame.truth;
    c.mask = impl->frame.mask.clone();
    c.diffuse = impl->frame.diffuse.empty() ? cv::Mat() : impl->frame.diffuse.clone();
    impl->cache.push_back(std::move(c));
  }
  if (!err.empty()) {
    GST_ELEMENT_ERROR(self, LIBRARY, FAILED, ("Rendering failed: %s", err.c_str()), (NULL));
    return GST_FLOW_ERROR;
  }

  if (gst_base_src_is_live(GST_BASE_SRC(self))) {
    const GstFlowReturn fr = wait_live(self, n, ft, dur, &pts);
    if (fr != GST_FLOW_OK)
      return fr;
  }
  GST_BUFFER_PTS(buffer) = pts;
  GST_BUFFER_DTS(buffer) = GST_CLOCK_TIME_NONE;
  GST_BUFFER_DURATION(buffer) = dur;
  GST_BUFFER_OFFSET(buffer) = n;
  GST_BUFFER_OFFSET_END(buffer) = n + 1;
  if (n == 0)
    GST_BUFFER_FLAG_SET(buffer, GST_BUFFER_FLAG_DISCONT);

  const sf::synth::FrameTruth &truth = impl->frame.truth;
  GstSfTruthMeta *meta = gst_buffer_add_sf_truth_meta(buffer, GST_VIDEO_INFO_WIDTH(&info),
                                                      GST_VIDEO_INFO_HEIGHT(&info));
  sf::synth::fillTruthMeta(meta, truth);
  if (want_mask && !impl->frame.mask.empty()) {
    GstBuffer *mb = NULL;
    if (gst_buffer_pool_acquire_buffer(impl->mask_pool, &mb, NULL) == GST_FLOW_OK) {
      GstVideoFrame mf;
      if (gst_video_frame_map(&mf, &impl->mask_info, mb, GST_MAP_WRITE)) {
        cv::Mat dst = sf::frameMat(&mf);
        impl->frame.mask.copyTo(dst);
        gst_video_frame_unmap(&mf);
      }
      gst_buffer_add_video_meta(mb, GST_VIDEO_FRAME_FLAG_NONE, GST_VIDEO_FORMAT_GRAY8,
                                GST_VIDEO_INFO_WIDTH(&info), GST_VIDEO_INFO_HEIGHT(&info));
      gst_sf_truth_meta_set_mask(meta, mb);
      gst_buffer_unref(mb);
    }
  }
  if (want_diffuse && !impl->frame.diffuse.empty()) {
    GstBuffer *db = gst_buffer_new_allocate(NULL, GST_VIDEO_INFO_SIZE(&info), NULL);
    GstVideoFrame df;
    if (gst_video_frame_map(&df, &info, db, GST_MAP_WRITE)) {
      convert_into(impl->frame.diffuse, &df);
      gst_video_frame_unmap(&df);
    }
    gst_buffer_add_video_meta(db, GST_VIDEO_FRAME_FLAG_NONE, GST_VIDEO_INFO_FORMAT(&info),
                              GST_VIDEO_INFO_WIDTH(&info), GST_VIDEO_INFO_HEIGHT(&info));
    gst_sf_truth_meta_set_diffuse(meta, db);
    gst_buffer_unref(db);
  }

  /* Side streams, stamped with the frame's running time (the segment starts at 0). */
  const double rt = (double)pts / GST_SECOND;
  const auto tracker = sf::synth::trackerSamples(truth, rt, (int64_t)n);
  const auto control = sf::synth::controlSamples(truth, rt, (int64_t)n);
  if (impl->tracker_file.isOpen())
    impl->tracker_file.write(tracker);
  if (impl->control_file.isOpen())
    impl->control_file.write(control);
  if ((impl->tracker_file.isOpen() && !impl->tracker_file.good()) ||
      (impl->control_file.isOpen() && !impl->control_file.good())) {
    GST_ELEMENT_ERROR(self, RESOURCE, WRITE, ("Could not write a side-stream file."), (NULL));
    return GST_FLOW_ERROR;
  }
  send_udp(self, &impl->tracker_udp, sf::synth::poseSamplesJson(tracker));
  send_udp(self, &impl->control_udp, sf::synth::poseSamplesJson(control));
#if HAVE_IGTL
  if (impl->tracker_igtl || impl->control_igtl)
    send_igtl(self, impl, tracker, control, rt);
#endif
  return GST_FLOW_OK;
}

static void gst_arm_synth_src_finalize(GObject *object) {
  GstArmSynthSrc *self = GST_ARM_SYNTH_SRC(object);
  g_free(self->scene_path);
  g_free(self->calibration);
  g_free(self->tracker_location);
  g_free(self->control_location);
  g_free(self->tracker_udp);
  g_free(self->control_udp);
  g_free(self->tree_location);
  G_OBJECT_CLASS(gst_arm_synth_src_parent_class)->finalize(object);
}

#define RW_READY (GParamFlags)(G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS | GST_PARAM_MUTABLE_READY)

static void gst_arm_synth_src_class_init(GstArmSynthSrcClass *klass) {
  GObjectClass *gobject_class = G_OBJECT_CLASS(klass);
  GstElementClass *element_class = GST_ELEMENT_CLASS(klass);
  GstBaseSrcClass *base_class = GST_BASE_SRC_CLASS(klass);
  GstPushSrcClass *push_class = GST_PUSH_SRC_CLASS(klass);

  gobject_class->set_property = gst_arm_synth_src_set_property;
  gobject_class->get_property = gst_arm_synth_src_get_property;
  gobject_class->finalize = gst_arm_synth_src_finalize;

  g_object_class_install_property(
      gobject_class, PROP_SCENE,
      g_param_spec_string(
          "scene", "Scene file",
          "JSON scene description (docs/synthetic-scenes.md); empty for the default scene. "
          "Properties that are set explicitly override the file",
          NULL, RW_READY));
  g_object_class_install_property(
      gobject_class, PROP_SEED,
      g_param_spec_uint(
          "seed", "Seed",
          "Seed of the textures, motion phases and noise: the same seed and scene give "
          "bit-identical frames (overrides the scene file's seed when set)",
          0, G_MAXUINT, DEFAULT_SEED, RW_READY));
  g_object_class_install_property(
      gobject_class, PROP_SEGMENTS,
      g_param_spec_int("segments", "Segments",
                       "Number of constant-curvature segments of the arm (rings: segments + 1)", 1,
                       4, DEFAULT_SEGMENTS, RW_READY));
  g_object_class_install_property(gobject_class, PROP_ARM_DIAMETER,
                                  g_param_spec_double("arm-diameter", "Arm diameter",
                                                      "Diameter of the arm tube (mm)", 1.0, 60.0,
                                                      DEFAULT_ARM_DIAMETER, RW_READY));
  g_object_class_install_property(gobject_class, PROP_RING_WIDTH,
                                  g_param_spec_double("ring-width", "Ring width",
                                                      "Width of the green ring bands (mm)", 0.2,
                                                      30.0, DEFAULT_RING_WIDTH, RW_READY));
  g_object_class_install_property(
      gobject_class, PROP_CALIBRATION,
      g_param_spec_string(
          "calibration", "Calibration",
          "OpenCV or ROS camera_info calibration file to render with (its size must match the "
          "caps); empty: a pinhole camera from the fov property",
          NULL, RW_READY));
  g_object_class_install_property(
      gobject_class, PROP_FOV,
      g_param_spec_double("fov", "Field of view",
                          "Horizontal field of view when no calibration is given (degrees)", 5.0,
                          170.0, DEFAULT_FOV, RW_READY));
  g_object_class_install_property(
      gobject_class, PROP_EXPOSURE,
      g_param_spec_double(
          "exposure", "Exposure",
          "Relative exposure (1.0 = nominal; the long exposure in alternate mode)", 0.0, 1000.0,
          DEFAULT_EXPOSURE,
          (GParamFlags)(G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS | GST_PARAM_MUTABLE_PLAYING)));
  g_object_class_install_property(
      gobject_class, PROP_EXPOSURE_MODE,
      g_param_spec_enum("exposure-mode", "Exposure mode",
                        "Single exposure, or alternating long/short frames (for hdrmerge)",
                        GST_TYPE_ARM_SYNTH_EXPOSURE_MODE, DEFAULT_EXPOSURE_MODE, RW_READY));
  g_object_class_install_property(
      gobject_class, PROP_EXPOSURE_RATIO,
      g_param_spec_double("exposure-ratio", "Exposure ratio",
                          "Long / short exposure ratio in alternate mode", 1.0, 1000.0,
                          DEFAULT_EXPOSURE_RATIO, RW_READY));
  g_object_class_install_property(gobject_class, PROP_NOISE,
                                  g_param_spec_double("noise", "Noise",
                                                      "Sensor noise standard deviation (8-bit DN)",
                                                      0.0, 100.0, DEFAULT_NOISE, RW_READY));
  g_object_class_install_property(
      gobject_class, PROP_VIGNETTING,
      g_param_spec_double("vignetting", "Vignetting",
                          "Strength of the cos^4 vignetting (0 = none, 1 = full)", 0.0, 1.0,
                          DEFAULT_VIGNETTING, RW_READY));
  g_object_class_install_property(
      gobject_class, PROP_MOTION_BLUR,
      g_param_spec_int(
          "motion-blur", "Motion blur",
          "Sub-frames averaged over the shutter time (1 = no motion blur; costs N renders)", 1, 32,
          DEFAULT_MOTION_BLUR, RW_READY));
  g_object_class_install_property(
      gobject_class, PROP_ANIMATE,
      g_param_spec_boolean("animate", "Animate",
                           "Move the arm, camera and instrument over time (FALSE: a still scene)",
                           DEFAULT_ANIMATE, RW_READY));
  g_object_class_install_property(
      gobject_class, PROP_INSTRUMENT,
      g_param_spec_boolean("instrument", "Instrument",
                           "Add a second instrument that partly occludes the arm",
                           DEFAULT_INSTRUMENT, RW_READY));
  g_object_class_install_property(
      gobject_class, PROP_PERTURBATION_MM,
      g_param_spec_double(
          "perturbation-mm", "Perturbation",
          "Tip deviation of the real arm from the commanded shape between perturbation-start "
          "and perturbation-end (mm; 0 = none; added to the scene's perturbations)",
          0.0, 200.0, DEFAULT_PERTURBATION_MM, RW_READY));
  g_object_class_install_property(
      gobject_class, PROP_PERTURBATION_START,
      g_param_spec_double("perturbation-start", "Perturbation start",
                          "Scene time at which the perturbation starts (s)", 0.0, 1e7,
                          DEFAULT_PERTURBATION_START, RW_READY));
  g_object_class_install_property(
      gobject_class, PROP_PERTURBATION_END,
      g_param_spec_double("perturbation-end", "Perturbation end",
                          "Scene time at which the perturbation ends (s)", 0.0, 1e7,
                          DEFAULT_PERTURBATION_END, RW_READY));
  g_object_class_install_property(
      gobject_class, PROP_TRUTH_MASK,
      g_param_spec_boolean(
          "truth-mask", "Truth mask", "Attach the arm mask (GRAY8) to the truth meta",
          DEFAULT_TRUTH_MASK,
          (GParamFlags)(G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS | GST_PARAM_MUTABLE_PLAYING)));
  g_object_class_install_property(
      gobject_class, PROP_TRUTH_DIFFUSE,
      g_param_spec_boolean(
          "truth-diffuse", "Truth diffuse",
          "Attach the noise-free, specular-free rendering (in the output format) to the truth "
          "meta",
          DEFAULT_TRUTH_DIFFUSE,
          (GParamFlags)(G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS | GST_PARAM_MUTABLE_PLAYING)));
  g_object_class_install_property(
      gobject_class, PROP_IS_LIVE,
      g_param_spec_boolean("is-live", "Is live",
                           "Act as a live source (frames paced by the clock, like a camera)",
                           DEFAULT_IS_LIVE, RW_READY));
  g_object_class_install_property(
      gobject_class, PROP_TRACKER_LOCATION,
      g_param_spec_string(
          "tracker-location", "Tracker file",
          "File for the tracker side stream (endoscope_locator and base_locator in tracker): "
          "CSV if the name ends in .csv, else JSON Lines",
          NULL, RW_READY));
  g_object_class_install_property(
      gobject_class, PROP_CONTROL_LOCATION,
      g_param_spec_string(
          "control-location", "Control file",
          "File for the control-model side stream (commanded connector<i> poses in sf_base): "
          "CSV if the name ends in .csv, else JSON Lines",
          NULL, RW_READY));
  g_object_class_install_property(
      gobject_class, PROP_TRACKER_UDP,
      g_param_spec_string(
          "tracker-udp", "Tracker UDP",
          "Send the tracker samples of every frame as one JSON datagram to udp://HOST:PORT", NULL,
          RW_READY));
  g_object_class_install_property(
      gobject_class, PROP_CONTROL_UDP,
      g_param_spec_string(
          "control-udp", "Control UDP",
          "Send the commanded connector poses of every frame as one JSON datagram to "
          "udp://HOST:PORT",
          NULL, RW_READY));
#if HAVE_IGTL
  g_object_class_install_property(
      gobject_class, PROP_TRACKER_IGTL_PORT,
      g_param_spec_int("tracker-igtl-port", "Tracker OpenIGTLink port",
                       "Serve the tracker samples as OpenIGTLink TRANSFORM messages (device "
                       "names endoscope_locator and base_locator, Unix time stamps) on this TCP "
                       "port of 127.0.0.1, to any number of clients. 0 = off, -1 = any free "
                       "port (read tracker-igtl-bound-port)",
                       -1, 65535, DEFAULT_IGTL_PORT, RW_READY));
  g_object_class_install_property(
      gobject_class, PROP_CONTROL_IGTL_PORT,
      g_param_spec_int("control-igtl-port", "Control OpenIGTLink port",
                       "Serve the commanded connector poses as OpenIGTLink TRANSFORM messages "
                       "(device names connector<i>) on this TCP port of 127.0.0.1. 0 = off, "
                       "-1 = any free port; the tracker's port serves both streams on one server",
                       -1, 65535, DEFAULT_IGTL_PORT, RW_READY));
  g_object_class_install_property(
      gobject_class, PROP_TRACKER_IGTL_BOUND_PORT,
      g_param_spec_int("tracker-igtl-bound-port", "Tracker OpenIGTLink bound port",
                       "The port the tracker OpenIGTLink server listens on while the element "
                       "runs (useful with tracker-igtl-port=-1); -1 when not serving",
                       -1, 65535, -1, (GParamFlags)(G_PARAM_READABLE | G_PARAM_STATIC_STRINGS)));
  g_object_class_install_property(
      gobject_class, PROP_CONTROL_IGTL_BOUND_PORT,
      g_param_spec_int("control-igtl-bound-port", "Control OpenIGTLink bound port",
                       "The port the control OpenIGTLink server listens on while the element "
                       "runs; -1 when not serving",
                       -1, 65535, -1, (GParamFlags)(G_PARAM_READABLE | G_PARAM_STATIC_STRINGS)));
#endif
  g_object_class_install_property(
      gobject_class, PROP_LOOP_FRAMES,
      g_param_spec_uint("loop-frames", "Loop frames",
                        "Pre-render and loop mode: render the first N frames once, then repeat "
                        "them (time stamps, truth and side streams continue; memory: N frames "
                        "of the output format plus masks). 0 renders every frame",
                        0, 10000, DEFAULT_LOOP_FRAMES, RW_READY));
  g_object_class_install_property(
      gobject_class, PROP_TREE_LOCATION,
      g_param_spec_string(
          "tree-location", "Tree configuration file",
          "Write the scene's transformation tree (hand-eye and base transforms, pose sources) "
          "as JSON for framexform at start",
          NULL, RW_READY));

  gst_element_class_set_static_metadata(
      element_class, "Synthetic STIFF-FLOP endoscopic scene", "Source/Video",
      "Renders a moving continuum arm with green ring markers in a synthetic endoscopic scene, "
      "with exact ground-truth metadata and tracker/control side streams",
      "gst-stiffflop developers");
  gst_element_class_add_static_pad_template(element_class, &src_template);
  gst_type_mark_as_plugin_api(GST_TYPE_ARM_SYNTH_EXPOSURE_MODE, (GstPluginAPIFlags)0);

  base_class->start = GST_DEBUG_FUNCPTR(gst_arm_synth_src_start);
  base_class->stop = GST_DEBUG_FUNCPTR(gst_arm_synth_src_stop);
  base_class->fixate = GST_DEBUG_FUNCPTR(gst_arm_synth_src_fixate);
  base_class->set_caps = GST_DEBUG_FUNCPTR(gst_arm_synth_src_set_caps);
  base_class->unlock = GST_DEBUG_FUNCPTR(gst_arm_synth_src_unlock);
  base_class->unlock_stop = GST_DEBUG_FUNCPTR(gst_arm_synth_src_unlock_stop);
  base_class->query = GST_DEBUG_FUNCPTR(gst_arm_synth_src_query);
  push_class->fill = GST_DEBUG_FUNCPTR(gst_arm_synth_src_fill);
}

static void gst_arm_synth_src_init(GstArmSynthSrc *self) {
  self->seed = DEFAULT_SEED;
  self->segments = DEFAULT_SEGMENTS;
  self->arm_diameter = DEFAULT_ARM_DIAMETER;
  self->ring_width = DEFAULT_RING_WIDTH;
  self->fov = DEFAULT_FOV;
  self->exposure = DEFAULT_EXPOSURE;
  self->exposure_mode = DEFAULT_EXPOSURE_MODE;
  self->exposure_ratio = DEFAULT_EXPOSURE_RATIO;
  self->noise = DEFAULT_NOISE;
  self->vignetting = DEFAULT_VIGNETTING;
  self->motion_blur = DEFAULT_MOTION_BLUR;
  self->animate = DEFAULT_ANIMATE;
  self->instrument = DEFAULT_INSTRUMENT;
  self->perturbation_mm = DEFAULT_PERTURBATION_MM;
  self->perturbation_start = DEFAULT_PERTURBATION_START;
  self->perturbation_end = DEFAULT_PERTURBATION_END;
  self->truth_mask = DEFAULT_TRUTH_MASK;
  self->truth_diffuse = DEFAULT_TRUTH_DIFFUSE;
  self->is_live = DEFAULT_IS_LIVE;
  self->loop_frames = DEFAULT_LOOP_FRAMES;
  self->tracker_igtl_port = DEFAULT_IGTL_PORT;
  self->control_igtl_port = DEFAULT_IGTL_PORT;
  self->tracker_igtl_bound_port = -1;
  self->control_igtl_bound_port = -1;
  self->explicitly_set = 0;
  self->live_offset = GST_CLOCK_TIME_NONE;
  self->clock_id = NULL;
  self->flushing = FALSE;
  gst_video_info_init(&self->info);
  gst_base_src_set_format(GST_BASE_SRC(self), GST_FORMAT_TIME);
  gst_base_src_set_live(GST_BASE_SRC(self), DEFAULT_IS_LIVE);
}
