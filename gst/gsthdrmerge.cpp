/* gst-stiffflop
 *
 * SECTION:element-hdrmerge
 * @title: hdrmerge
 *
 * Light-weight HDR for endoscopy: combines a long and a short exposure of the same scene into
 * one frame at the camera's frame rate (STIFF-FLOP design, section 8.2.3.2).
 *
 * Two ways to feed it:
 *
 * - `mode=pads` (default): two always sink pads, `long` and `short`. Frames are paired by
 *   time stamp (GstVideoAggregator: for each output interval the frame of each pad that
 *   covers it); one output frame per pair. Both inputs must have the same size and format.
 * - `mode=alternating`: one stream whose frames alternate long/short exposures, linked to
 *   either pad (the other pad stays unlinked). Consecutive frames are paired, the brighter one
 *   of each pair is taken as the long exposure, and the output runs at half the input rate,
 *   each output frame time-stamped with the start of its pair and lasting both frames.
 *
 * Methods (`method`): `fusion` (default), a fast exposure fusion in the style of Mertens et
 * al. (weights and a Laplacian pyramid on 1/8-size thumbnails, one full-size pass), and `hsv`,
 * the design document's merge as written (white areas of the long image get the short
 * image's value added, then the value channel is scaled back into range), in one pass.
 * With `deghost` (default on) areas where the two exposures disagree (motion between them)
 * are taken from the long exposure alone, so a moving arm leaves no double edges.
 *
 * Degraded modes, never a hang (see docs/hdrmerge.md):
 * - one pad at EOS, or starved in a live pipeline (the aggregator times out after its
 *   latency): the other exposure is passed through unchanged, counted in
 *   `single-exposure-frames`, with one warning message per episode. In a non-live pipeline a
 *   pad that never delivers blocks, as for every GstAggregator (it cannot know whether data
 *   will come).
 * - pairs whose time stamps differ by more than `max-offset`: dropped, counted in
 *   `pairs-dropped`, with a warning message (the first one, then every 100th).
 * - identical exposures: `fusion` returns the input within 1 level, `hsv` returns it exactly.
 *
 * Metadata of the long frame (stiffflop metas included) is copied to the output.
 *
 * ## Example launch lines
 * |[
 * gst-launch-1.0 hdrmerge name=m ! videoconvert ! autovideosink \
 *     v4l2src device=/dev/video0 ! videoconvert ! m.long \
 *     v4l2src device=/dev/video1 ! videoconvert ! m.short
 * ]|
 * |[
 * gst-launch-1.0 armsynthsrc exposure-mode=alternating ! hdrmerge mode=alternating ! \
 *     ringdetect ! fakesink
 * ]|
 */
#ifdef HAVE_CONFIG_H
#include "config.h"
#endif

#include <exception>

#include <gst/video/gstvideoaggregator.h>
#include <gst/video/video.h>

#include <opencv2/core.hpp>

#include "common/sf-element-util.h"
#include "hdr/hdr_merge.h"

GST_DEBUG_CATEGORY_STATIC(gst_hdr_merge_debug);
#define GST_CAT_DEFAULT gst_hdr_merge_debug

typedef enum {
  GST_HDR_MERGE_METHOD_HSV = 0,
  GST_HDR_MERGE_METHOD_FUSION = 1,
} GstHdrMergeMethod;

typedef enum {
  GST_HDR_MERGE_MODE_PADS = 0,
  GST_HDR_MERGE_MODE_ALTERNATING = 1,
} GstHdrMergeMode;

#define GST_TYPE_HDR_MERGE_METHOD (gst_hdr_merge_method_get_type())
static GType gst_hdr_merge_method_get_type(void) {
  static GType type = 0;
  static const GEnumValue values[] = {
      {GST_HDR_MERGE_METHOD_HSV,
       "The design document's merge: V of the short image added in the white areas of the "
       "long one, value channel scaled back into range (one pass)",
       "hsv"},
      {GST_HDR_MERGE_METHOD_FUSION,
       "Fast exposure fusion (Mertens-style weights and pyramid on thumbnails)", "fusion"},
      {0, NULL, NULL},
  };
  if (g_once_init_enter(&type)) {
    GType t = g_enum_register_static("GstHdrMergeMethod", values);
    g_once_init_leave(&type, t);
  }
  return type;
}

#define GST_TYPE_HDR_MERGE_MODE (gst_hdr_merge_mode_get_type())
static GType gst_hdr_merge_mode_get_type(void) {
  static GType type = 0;
  static const GEnumValue values[] = {
      {GST_HDR_MERGE_MODE_PADS, "Two inputs on the long and short pads, paired by time stamp",
       "pads"},
      {GST_HDR_MERGE_MODE_ALTERNATING,
       "One input (on either pad) alternating long and short exposures; consecutive frames "
       "are paired, output at half the input rate",
       "alternating"},
      {0, NULL, NULL},
  };
  if (g_once_init_enter(&type)) {
    GType t = g_enum_register_static("GstHdrMergeMode", values);
    g_once_init_leave(&type, t);
  }
  return type;
}

#define DEFAULT_METHOD GST_HDR_MERGE_METHOD_FUSION
#define DEFAULT_MODE GST_HDR_MERGE_MODE_PADS
#define DEFAULT_DEGHOST TRUE
#define DEFAULT_MAX_OFFSET 0

/* C++ state, new'ed in _init, deleted in finalize. */
struct HdrMergeImpl {
  sf::hdr::HdrMerger merger;
  /* alternating mode: the first frame of the pair being collected (pad lock of the input) */
  GMutex hold_lock;
  GstBuffer *held = nullptr;
  /* aggregate thread only */
  enum class Action { Merge, PassLong, PassShort, Drop } action = Action::Drop;
  bool warned_single = false;
  guint64 drops_since_warning = 0;
  bool warned_mismatch = false;
};

#define GST_TYPE_HDR_MERGE (gst_hdr_merge_get_type())
G_DECLARE_FINAL_TYPE(GstHdrMerge, gst_hdr_merge, GST, HDR_MERGE, GstVideoAggregator)

struct _GstHdrMerge {
  GstVideoAggregator parent;
  GstVideoAggregatorPad *long_pad;
  GstVideoAggregatorPad *short_pad;

  /* properties (object lock) */
  GstHdrMergeMethod method;
  GstHdrMergeMode mode;
  gboolean deghost;
  guint64 max_offset;

  /* statistics (object lock) */
  guint64 pairs_merged;
  guint64 pairs_dropped;
  guint64 single_exposure_frames;
  gdouble last_level_ratio;
  gdouble last_motion_fraction;

  /* set in READY->PAUSED: the pad carrying the alternating stream */
  GstVideoAggregatorPad *input_pad;
  HdrMergeImpl *impl;
};

enum {
  PROP_0,
  PROP_METHOD,
  PROP_MODE,
  PROP_DEGHOST,
  PROP_MAX_OFFSET,
  PROP_PAIRS_MERGED,
  PROP_PAIRS_DROPPED,
  PROP_SINGLE_EXPOSURE_FRAMES,
  PROP_LEVEL_RATIO,
  PROP_MOTION_FRACTION,
};

G_DEFINE_TYPE_WITH_CODE(GstHdrMerge, gst_hdr_merge, GST_TYPE_VIDEO_AGGREGATOR,
                        GST_DEBUG_CATEGORY_INIT(gst_hdr_merge_debug, "hdrmerge", 0,
                                                "stiffflop long/short exposure merge"));
GST_ELEMENT_REGISTER_DEFINE(hdrmerge, "hdrmerge", GST_RANK_NONE, GST_TYPE_HDR_MERGE);

#define HDR_CAPS GST_VIDEO_CAPS_MAKE("{ RGB, BGR, RGBx, BGRx, xRGB, xBGR }")

static GstStaticPadTemplate long_template =
    GST_STATIC_PAD_TEMPLATE("long", GST_PAD_SINK, GST_PAD_ALWAYS, GST_STATIC_CAPS(HDR_CAPS));
static GstStaticPadTemplate short_template =
    GST_STATIC_PAD_TEMPLATE("short", GST_PAD_SINK, GST_PAD_ALWAYS, GST_STATIC_CAPS(HDR_CAPS));
static GstStaticPadTemplate src_template =
    GST_STATIC_PAD_TEMPLATE("src", GST_PAD_SRC, GST_PAD_ALWAYS, GST_STATIC_CAPS(HDR_CAPS));

static int color_offset_for(GstVideoFormat f) {
  return (f == GST_VIDEO_FORMAT_xRGB || f == GST_VIDEO_FORMAT_xBGR) ? 1 : 0;
}

static GstClockTime pad_running_time(GstVideoAggregatorPad *pad, GstBuffer *buf) {
  GstAggregatorPad *apad = GST_AGGREGATOR_PAD(pad);
  if (!GST_BUFFER_PTS_IS_VALID(buf))
    return GST_CLOCK_TIME_NONE;
  GST_OBJECT_LOCK(apad);
  GstClockTime rt =
      gst_segment_to_running_time(&apad->segment, GST_FORMAT_TIME, GST_BUFFER_PTS(buf));
  GST_OBJECT_UNLOCK(apad);
  return rt;
}

static void gst_hdr_merge_set_property(GObject *object, guint prop_id, const GValue *value,
                                       GParamSpec *pspec) {
  GstHdrMerge *self = GST_HDR_MERGE(object);
  GST_OBJECT_LOCK(self);
  switch (prop_id) {
  case PROP_METHOD:
    self->method = (GstHdrMergeMethod)g_value_get_enum(value);
    break;
  case PROP_MODE:
    if (GST_STATE(self) > GST_STATE_READY) {
      GST_OBJECT_UNLOCK(self);
      g_warning("hdrmerge: mode can only be changed in the NULL or READY state");
      return;
    }
    self->mode = (GstHdrMergeMode)g_value_get_enum(value);
    break;
  case PROP_DEGHOST:
    self->deghost = g_value_get_boolean(value);
    break;
  case PROP_MAX_OFFSET:
    self->max_offset = g_value_get_uint64(value);
    break;
  default:
    G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec);
    break;
  }
  GST_OBJECT_UNLOCK(self);
}

static void gst_hdr_merge_get_property(GObject *object, guint prop_id, GValue *value,
                                       GParamSpec *pspec) {
  GstHdrMerge *self = GST_HDR_MERGE(object);
  GST_OBJECT_LOCK(self);
  switch (prop_id) {
  case PROP_METHOD:
    g_value_set_enum(value, self->method);
    break;
  case PROP_MODE:
    g_value_set_enum(value, self->mode);
    break;
  case PROP_DEGHOST:
    g_value_set_boolean(value, self->deghost);
    break;
  case PROP_MAX_OFFSET:
    g_value_set_uint64(value, self->max_offset);
    break;
  case PROP_PAIRS_MERGED:
    g_value_set_uint64(value, self->pairs_merged);
    break;
  case PROP_PAIRS_DROPPED:
    g_value_set_uint64(value, self->pairs_dropped);
    break;
  case PROP_SINGLE_EXPOSURE_FRAMES:
    g_value_set_uint64(value, self->single_exposure_frames);
    break;
  case PROP_LEVEL_RATIO:
    g_value_set_double(value, self->last_level_ratio);
    break;
  case PROP_MOTION_FRACTION:
    g_value_set_double(value, self->last_motion_fraction);
    break;
  default:
    G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec);
    break;
  }
  GST_OBJECT_UNLOCK(self);
}

static void drop_held(GstHdrMerge *self) {
  g_mutex_lock(&self->impl->hold_lock);
  GstBuffer *held = self->impl->held;
  self->impl->held = NULL;
  g_mutex_unlock(&self->impl->hold_lock);
  if (held)
    gst_buffer_unref(held);
}

/* Alternating mode: the unused pad is finished at once (stream-start, segment, EOS), so the
 * aggregator never waits for it. */
static gboolean finish_unused_pad(GstHdrMerge *self, GstPad *pad) {
  gchar *id = g_strdup_printf("hdrmerge-unused-%s", GST_PAD_NAME(pad));
  gboolean ok = gst_pad_send_event(pad, gst_event_new_stream_start(id));
  g_free(id);
  GstSegment seg;
  gst_segment_init(&seg, GST_FORMAT_TIME);
  ok = ok && gst_pad_send_event(pad, gst_event_new_segment(&seg));
  ok = ok && gst_pad_send_event(pad, gst_event_new_eos());
  if (!ok)
    GST_WARNING_OBJECT(self, "could not finish the unused pad %s", GST_PAD_NAME(pad));
  return ok;
}

static GstStateChangeReturn gst_hdr_merge_change_state(GstElement *element,
                                                       GstStateChange transition) {
  GstHdrMerge *self = GST_HDR_MERGE(element);

  if (transition == GST_STATE_CHANGE_READY_TO_PAUSED) {
    GST_OBJECT_LOCK(self);
    const GstHdrMergeMode mode = self->mode;
    GST_OBJECT_UNLOCK(self);
    self->input_pad = NULL;
    if (mode == GST_HDR_MERGE_MODE_ALTERNATING) {
      const gboolean l = gst_pad_is_linked(GST_PAD(self->long_pad));
      const gboolean s = gst_pad_is_linked(GST_PAD(self->short_pad));
      if (l == s) {
        GST_ELEMENT_ERROR(
            self, CORE, NEGOTIATION,
            ("In alternating mode hdrmerge takes one input: link either the long or the "
             "short pad, not %s.",
             l ? "both" : "neither"),
            ("mode=alternating, long linked %d, short linked %d", l, s));
        return GST_STATE_CHANGE_FAILURE;
      }
      self->input_pad = l ? self->long_pad : self->short_pad;
    }
  }

  GstStateChangeReturn ret =
      GST_ELEMENT_CLASS(gst_hdr_merge_parent_class)->change_state(element, transition);
  if (ret == GST_STATE_CHANGE_FAILURE)
    return ret;

  switch (transition) {
  case GST_STATE_CHANGE_READY_TO_PAUSED:
    if (self->input_pad) {
      GstPad *unused =
          GST_PAD(self->input_pad == self->long_pad ? self->short_pad : self->long_pad);
      finish_unused_pad(self, unused);
    }
    break;
  case GST_STATE_CHANGE_PAUSED_TO_READY:
    drop_held(self);
    break;
  default:
    break;
  }
  return ret;
}

static gboolean gst_hdr_merge_start(GstAggregator *agg) {
  GstHdrMerge *self = GST_HDR_MERGE(agg);
  GST_OBJECT_LOCK(self);
  self->pairs_merged = self->pairs_dropped = self->single_exposure_frames = 0;
  self->last_level_ratio = 0.0;
  self->last_motion_fraction = 0.0;
  GST_OBJECT_UNLOCK(self);
  self->impl->warned_single = false;
  self->impl->warned_mismatch = false;
  self->impl->drops_since_warning = 0;
  return GST_AGGREGATOR_CLASS(gst_hdr_merge_parent_class)->start(agg);
}

static GstFlowReturn gst_hdr_merge_flush(GstAggregator *agg) {
  drop_held(GST_HDR_MERGE(agg));
  return GST_AGGREGATOR_CLASS(gst_hdr_merge_parent_class)->flush(agg);
}

/* Alternating mode pairs consecutive buffers here, as they leave the pad queue: the first is
 * held, the second is re-stamped to span both and carries the first as a parent-buffer meta.
 * Called with the pad's lock held, on the aggregator thread. */
static GstBuffer *gst_hdr_merge_clip(GstAggregator *agg, GstAggregatorPad *pad, GstBuffer *buf) {
  GstHdrMerge *self = GST_HDR_MERGE(agg);
  if (GST_VIDEO_AGGREGATOR_PAD(pad) != self->input_pad)
    return buf;
  if (!GST_BUFFER_PTS_IS_VALID(buf)) {
    GST_WARNING_OBJECT(self, "dropping a buffer without time stamp");
    gst_buffer_unref(buf);
    return NULL;
  }
  GstVideoInfo *info = &GST_VIDEO_AGGREGATOR_PAD(pad)->info;
  GstClockTime period = GST_VIDEO_INFO_FPS_N(info) > 0
                            ? gst_util_uint64_scale_int(GST_SECOND, GST_VIDEO_INFO_FPS_D(info),
                                                        GST_VIDEO_INFO_FPS_N(info))
                            : GST_BUFFER_DURATION(buf);

  g_mutex_lock(&self->impl->hold_lock);
  GstBuffer *first = self->impl->held;
  if (first) {
    const GstClockTime t0 = GST_BUFFER_PTS(first), t1 = GST_BUFFER_PTS(buf);
    /* a gap (lost frame) breaks the pairing: start a new pair with this frame */
    const bool contiguous =
        t1 > t0 && (!GST_CLOCK_TIME_IS_VALID(period) || t1 - t0 <= period + period / 2);
    if (!contiguous) {
      GST_DEBUG_OBJECT(self,
                       "discontinuity (%" GST_TIME_FORMAT " -> %" GST_TIME_FORMAT
                       "), dropping the unpaired frame",
                       GST_TIME_ARGS(t0), GST_TIME_ARGS(t1));
      self->impl->held = buf;
      g_mutex_unlock(&self->impl->hold_lock);
      gst_buffer_unref(first);
      return NULL;
    }
    self->impl->held = NULL;
    g_mutex_unlock(&self->impl->hold_lock);
    GstClockTime end = GST_BUFFER_DURATION_IS_VALID(buf)
                           ? t1 + GST_BUFFER_DURATION(buf)
                           : (GST_CLOCK_TIME_IS_VALID(period) ? t1 + period : GST_CLOCK_TIME_NONE);
    buf = gst_buffer_make_writable(buf);
    GST_BUFFER_PTS(buf) = t0;
    GST_BUFFER_DTS(buf) = GST_CLOCK_TIME_NONE;
    GST_BUFFER_DURATION(buf) = GST_CLOCK_TIME_IS_VALID(end) ? end - t0 : GST_CLOCK_TIME_NONE;
    gst_buffer_add_parent_buffer_meta(buf, first);
    gst_buffer_unref(first);
    return buf;
  }
  self->impl->held = buf;
  g_mutex_unlock(&self->impl->hold_lock);
  return NULL;
}

/* The first frame of an alternating pair (the parent-buffer meta added in clip). */
static GstBuffer *pair_first_buffer(GstBuffer *second) {
  gpointer state = NULL;
  GstMeta *meta;
  /* metas are prepended, so the first one found is the one added last, ours */
  while ((meta = gst_buffer_iterate_meta_filtered(second, &state, GST_PARENT_BUFFER_META_API_TYPE)))
    return ((GstParentBufferMeta *)meta)->buffer;
  return NULL;
}

static GstCaps *gst_hdr_merge_fixate_src_caps(GstAggregator *agg, GstCaps *caps) {
  GstHdrMerge *self = GST_HDR_MERGE(agg);
  caps = GST_AGGREGATOR_CLASS(gst_hdr_merge_parent_class)->fixate_src_caps(agg, caps);
  GST_OBJECT_LOCK(self);
  const gboolean alternating = self->mode == GST_HDR_MERGE_MODE_ALTERNATING;
  GST_OBJECT_UNLOCK(self);
  if (!alternating || !self->input_pad)
    return caps;
  const GstVideoInfo *in = &self->input_pad->info;
  if (GST_VIDEO_INFO_FPS_N(in) <= 0)
    return caps;
  /* one output per pair: half the input rate */
  gint n = 0, d = 1;
  gst_util_fraction_multiply(GST_VIDEO_INFO_FPS_N(in), GST_VIDEO_INFO_FPS_D(in), 1, 2, &n, &d);
  caps = gst_caps_make_writable(caps);
  gst_caps_set_simple(caps, "framerate", GST_TYPE_FRACTION, n, d, NULL);
  return caps;
}

static GstVideoAggregatorPad *other_pad(GstHdrMerge *self, GstAggregatorPad *pad) {
  return GST_VIDEO_AGGREGATOR_PAD(pad) == self->long_pad ? self->short_pad : self->long_pad;
}

static gboolean gst_hdr_merge_sink_event(GstAggregator *agg, GstAggregatorPad *pad,
                                         GstEvent *event) {
  GstHdrMerge *self = GST_HDR_MERGE(agg);
  if (GST_EVENT_TYPE(event) == GST_EVENT_CAPS) {
    GstCaps *caps;
    gst_event_parse_caps(event, &caps);
    GstCaps *other = gst_pad_get_current_caps(GST_PAD(other_pad(self, pad)));
    GstVideoInfo a, b;
    if (other && gst_video_info_from_caps(&a, caps) && gst_video_info_from_caps(&b, other) &&
        (a.width != b.width || a.height != b.height ||
         GST_VIDEO_INFO_FORMAT(&a) != GST_VIDEO_INFO_FORMAT(&b))) {
      const gboolean is_long = GST_VIDEO_AGGREGATOR_PAD(pad) == self->long_pad;
      const GstVideoInfo *li = is_long ? &a : &b, *si = is_long ? &b : &a;
      GST_ELEMENT_ERROR(
          self, STREAM, FORMAT,
          ("The long and short exposures must have the same size and format, got %dx%d %s on "
           "'long' and %dx%d %s on 'short' (add videoscale/videoconvert on one input).",
           li->width, li->height, GST_VIDEO_INFO_NAME(li), si->width, si->height,
           GST_VIDEO_INFO_NAME(si)),
          ("caps %" GST_PTR_FORMAT " vs %" GST_PTR_FORMAT, caps, other));
      gst_caps_unref(other);
      gst_event_unref(event);
      return FALSE;
    }
    if (other)
      gst_caps_unref(other);
  }
  return GST_AGGREGATOR_CLASS(gst_hdr_merge_parent_class)->sink_event(agg, pad, event);
}

static GstFlowReturn gst_hdr_merge_create_output_buffer(GstVideoAggregator *vagg,
                                                        GstBuffer **outbuf) {
  GstHdrMerge *self = GST_HDR_MERGE(vagg);
  HdrMergeImpl *impl = self->impl;
  using Action = HdrMergeImpl::Action;

  GST_OBJECT_LOCK(self);
  GstClockTime max_offset = self->max_offset;
  GST_OBJECT_UNLOCK(self);

  *outbuf = NULL;
  if (self->input_pad) {
    GstBuffer *cur = gst_video_aggregator_pad_get_current_buffer(self->input_pad);
    if (!cur || !pair_first_buffer(cur))
      return GST_FLOW_OK; /* nothing new: the pad is at EOS */
    impl->action = Action::Merge;
  } else {
    GstBuffer *lb = gst_video_aggregator_pad_get_current_buffer(self->long_pad);
    GstBuffer *sb = gst_video_aggregator_pad_get_current_buffer(self->short_pad);
    if (max_offset == 0) { /* one input frame duration */
      const GstVideoInfo *i = &self->long_pad->info;
      if (GST_VIDEO_INFO_FPS_N(i) <= 0)
        i = &self->short_pad->info;
      max_offset = GST_VIDEO_INFO_FPS_N(i) > 0
                       ? gst_util_uint64_scale_int(GST_SECOND, GST_VIDEO_INFO_FPS_D(i),
                                                   GST_VIDEO_INFO_FPS_N(i))
                       : 40 * GST_MSECOND;
    }
    GstClockTime offset = 0;
    bool wild = false;
    if (lb && sb) {
      const GstClockTime a = pad_running_time(self->long_pad, lb);
      const GstClockTime b = pad_running_time(self->short_pad, sb);
      if (GST_CLOCK_TIME_IS_VALID(a) && GST_CLOCK_TIME_IS_VALID(b)) {
        offset = a > b ? a - b : b - a;
        wild = offset > max_offset;
      }
      impl->action = wild ? Action::Drop : Action::Merge;
    } else if (lb || sb) {
      /* one exposure only: if the other pad has data queued far away in time, the streams
       * are offset (drop); if it is finished or starved, pass the present one through */
      GstVideoAggregatorPad *present = lb ? self->long_pad : self->short_pad;
      GstVideoAggregatorPad *missing = lb ? self->short_pad : self->long_pad;
      GstBuffer *queued = gst_aggregator_pad_peek_buffer(GST_AGGREGATOR_PAD(missing));
      if (queued) {
        const GstClockTime a = pad_running_time(present, lb ? lb : sb);
        const GstClockTime b = pad_running_time(missing, queued);
        if (GST_CLOCK_TIME_IS_VALID(a) && GST_CLOCK_TIME_IS_VALID(b)) {
          offset = a > b ? a - b : b - a;
          wild = offset > max_offset;
        }
        gst_buffer_unref(queued);
      }
      impl->action = wild ? Action::Drop : (lb ? Action::PassLong : Action::PassShort);
    } else {
      return GST_FLOW_OK; /* no input for this interval */
    }
    if (wild) {
      GST_OBJECT_LOCK(self);
      const guint64 dropped = ++self->pairs_dropped;
      GST_OBJECT_UNLOCK(self);
      if (impl->drops_since_warning++ % 100 == 0)
        GST_ELEMENT_WARNING_WITH_DETAILS(
            self, STREAM, FAILED,
            ("The long and short exposures are %.1f ms apart (more than max-offset, %.1f ms): "
             "dropping the pair.",
             offset / 1e6, max_offset / 1e6),
            ("%" G_GUINT64_FORMAT " pairs dropped so far", dropped),
            ("warning-type", G_TYPE_STRING, "pair-offset", "offset", G_TYPE_UINT64, offset,
             "pairs-dropped", G_TYPE_UINT64, dropped, NULL));
      return GST_FLOW_OK;
    }
    if (impl->action == Action::Merge) {
      impl->warned_single = false;
    } else if (!impl->warned_single) {
      impl->warned_single = true;
      const bool long_missing = impl->action == Action::PassShort;
      GST_ELEMENT_WARNING_WITH_DETAILS(
          self, STREAM, FAILED,
          ("The %s exposure is missing (end of stream or no data in time): passing the %s "
           "exposure through unmerged.",
           long_missing ? "long" : "short", long_missing ? "short" : "long"),
          (NULL),
          ("warning-type", G_TYPE_STRING, "single-exposure", "missing", G_TYPE_STRING,
           long_missing ? "long" : "short", NULL));
    }
  }
  return GST_VIDEO_AGGREGATOR_CLASS(gst_hdr_merge_parent_class)->create_output_buffer(vagg, outbuf);
}

static gboolean copy_meta(GstBuffer *in, GstMeta **meta, gpointer user_data) {
  GstBuffer *out = GST_BUFFER(user_data);
  const GstMetaInfo *info = (*meta)->info;
  if (info->api == GST_VIDEO_META_API_TYPE || info->api == GST_PARENT_BUFFER_META_API_TYPE ||
      gst_meta_api_type_has_tag(info->api, g_quark_from_static_string(GST_META_TAG_MEMORY_STR)))
    return TRUE;
  if (info->transform_func) {
    GstMetaTransformCopy copy = {FALSE, 0, (gsize)-1};
    info->transform_func(out, *meta, in, _gst_meta_transform_copy, &copy);
  }
  return TRUE;
}

static GstFlowReturn gst_hdr_merge_aggregate_frames(GstVideoAggregator *vagg, GstBuffer *outbuf) {
  GstHdrMerge *self = GST_HDR_MERGE(vagg);
  HdrMergeImpl *impl = self->impl;
  using Action = HdrMergeImpl::Action;

  GST_OBJECT_LOCK(self);
  sf::hdr::MergeParams params;
  params.method =
      self->method == GST_HDR_MERGE_METHOD_HSV ? sf::hdr::Method::Hsv : sf::hdr::Method::Fusion;
  params.deghost = self->deghost;
  GST_OBJECT_UNLOCK(self);

  GstVideoFrame out_frame, first_frame;
  gboolean first_mapped = FALSE;
  GstVideoFrame *lf = NULL, *sf = NULL;
  GstBuffer *long_buf = NULL;
  GstFlowReturn ret = GST_FLOW_OK;
  sf::hdr::MergeStats stats;

  if (!gst_video_frame_map(&out_frame, &vagg->info, outbuf, GST_MAP_WRITE)) {
    GST_ELEMENT_ERROR(self, RESOURCE, WRITE, ("Could not map the output frame."), (NULL));
    return GST_FLOW_ERROR;
  }

  try {
    if (self->input_pad) {
      GstVideoFrame *second = gst_video_aggregator_pad_get_prepared_frame(self->input_pad);
      GstBuffer *first = pair_first_buffer(second->buffer);
      if (!gst_video_frame_map(&first_frame, &self->input_pad->info, first, GST_MAP_READ)) {
        gst_video_frame_unmap(&out_frame);
        GST_ELEMENT_ERROR(self, RESOURCE, READ, ("Could not map an input frame."), (NULL));
        return GST_FLOW_ERROR;
      }
      first_mapped = TRUE;
      const int off = color_offset_for(GST_VIDEO_FRAME_FORMAT(second));
      const double m1 = sf::hdr::meanLuma(sf::frameMat(&first_frame), off);
      const double m2 = sf::hdr::meanLuma(sf::frameMat(second), off);
      lf = m1 >= m2 ? &first_frame : second;
      sf = m1 >= m2 ? second : &first_frame;
      long_buf = m1 >= m2 ? first : second->buffer;
      impl->action = Action::Merge;
    } else {
      lf = gst_video_aggregator_pad_get_prepared_frame(self->long_pad);
      sf = gst_video_aggregator_pad_get_prepared_frame(self->short_pad);
      long_buf = lf ? lf->buffer : NULL;
    }

    cv::Mat out = sf::frameMat(&out_frame);
    if (impl->action == Action::Merge && lf && sf) {
      const int off = color_offset_for(GST_VIDEO_FRAME_FORMAT(lf));
      impl->merger.merge(sf::frameMat(lf), sf::frameMat(sf), off, params, out, &stats);
      GST_OBJECT_LOCK(self);
      self->pairs_merged++;
      self->last_level_ratio = stats.level_ratio;
      self->last_motion_fraction = stats.motion_fraction;
      GST_OBJECT_UNLOCK(self);
    } else {
      GstVideoFrame *only = lf ? lf : sf;
      if (only)
        gst_video_frame_copy(&out_frame, only);
      if (!lf && sf)
        long_buf = sf->buffer;
      GST_OBJECT_LOCK(self);
      self->single_exposure_frames++;
      GST_OBJECT_UNLOCK(self);
    }
  } catch (const std::exception &e) {
    GST_ELEMENT_ERROR(self, LIBRARY, FAILED, ("The exposure merge failed."), ("%s", e.what()));
    ret = GST_FLOW_ERROR;
  }

  if (first_mapped)
    gst_video_frame_unmap(&first_frame);
  gst_video_frame_unmap(&out_frame);
  if (ret == GST_FLOW_OK && long_buf)
    gst_buffer_foreach_meta(long_buf, copy_meta, outbuf);
  return ret;
}

static void gst_hdr_merge_finalize(GObject *object) {
  GstHdrMerge *self = GST_HDR_MERGE(object);
  if (self->impl->held)
    gst_buffer_unref(self->impl->held);
  g_mutex_clear(&self->impl->hold_lock);
  delete self->impl;
  G_OBJECT_CLASS(gst_hdr_merge_parent_class)->finalize(object);
}

static void gst_hdr_merge_class_init(GstHdrMergeClass *klass) {
  GObjectClass *gobject_class = G_OBJECT_CLASS(klass);
  GstElementClass *element_class = GST_ELEMENT_CLASS(klass);
  GstAggregatorClass *agg_class = GST_AGGREGATOR_CLASS(klass);
  GstVideoAggregatorClass *vagg_class = GST_VIDEO_AGGREGATOR_CLASS(klass);

  gobject_class->set_property = gst_hdr_merge_set_property;
  gobject_class->get_property = gst_hdr_merge_get_property;
  gobject_class->finalize = gst_hdr_merge_finalize;

  const GParamFlags rw = (GParamFlags)(G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS);
  const GParamFlags ro = (GParamFlags)(G_PARAM_READABLE | G_PARAM_STATIC_STRINGS);
  g_object_class_install_property(
      gobject_class, PROP_METHOD,
      g_param_spec_enum("method", "Method",
                        "How the two exposures are combined: fast exposure fusion, or the design "
                        "document's HSV merge",
                        GST_TYPE_HDR_MERGE_METHOD, DEFAULT_METHOD,
                        (GParamFlags)(rw | GST_PARAM_MUTABLE_PLAYING)));
  g_object_class_install_property(
      gobject_class, PROP_MODE,
      g_param_spec_enum(
          "mode", "Mode",
          "Where the exposures come from: the long and short pads, or one stream alternating "
          "long and short frames",
          GST_TYPE_HDR_MERGE_MODE, DEFAULT_MODE, (GParamFlags)(rw | GST_PARAM_MUTABLE_READY)));
  g_object_class_install_property(
      gobject_class, PROP_DEGHOST,
      g_param_spec_boolean(
          "deghost", "Deghost",
          "Detect motion between the two exposures and take moving areas from the long "
          "exposure alone, so that moving objects leave no double edges",
          DEFAULT_DEGHOST, (GParamFlags)(rw | GST_PARAM_MUTABLE_PLAYING)));
  g_object_class_install_property(
      gobject_class, PROP_MAX_OFFSET,
      g_param_spec_uint64(
          "max-offset", "Maximum offset",
          "Largest difference between the running times of a long and a short frame that are "
          "merged, in nanoseconds; pairs further apart are dropped with a warning. 0 means one "
          "frame duration of the inputs (pads mode only)",
          0, G_MAXUINT64, DEFAULT_MAX_OFFSET, (GParamFlags)(rw | GST_PARAM_MUTABLE_PLAYING)));
  g_object_class_install_property(
      gobject_class, PROP_PAIRS_MERGED,
      g_param_spec_uint64(
          "pairs-merged", "Pairs merged",
          "Number of output frames merged from two exposures since the element started", 0,
          G_MAXUINT64, 0, ro));
  g_object_class_install_property(
      gobject_class, PROP_PAIRS_DROPPED,
      g_param_spec_uint64(
          "pairs-dropped", "Pairs dropped",
          "Number of pairs dropped because their time stamps were more than max-offset apart", 0,
          G_MAXUINT64, 0, ro));
  g_object_class_install_property(
      gobject_class, PROP_SINGLE_EXPOSURE_FRAMES,
      g_param_spec_uint64(
          "single-exposure-frames", "Single-exposure frames",
          "Number of output frames passed through from one exposure because the other was "
          "missing (end of stream, or starved in a live pipeline)",
          0, G_MAXUINT64, 0, ro));
  g_object_class_install_property(
      gobject_class, PROP_LEVEL_RATIO,
      g_param_spec_double(
          "level-ratio", "Level ratio",
          "Ratio of the long to the short frame's 8-bit levels over well-exposed pixels, of "
          "the last merged pair (1 for identical exposures)",
          0.0, G_MAXDOUBLE, 0.0, ro));
  g_object_class_install_property(
      gobject_class, PROP_MOTION_FRACTION,
      g_param_spec_double(
          "motion-fraction", "Motion fraction",
          "Fraction of the last merged frame (in 8x8 cells) where motion between the exposures "
          "was detected",
          0.0, 1.0, 0.0, ro));

  gst_element_class_set_static_metadata(
      element_class, "Long/short exposure HDR merge", "Filter/Effect/Video",
      "Combines a long and a short exposure (two pads, or one alternating stream) into one "
      "frame with a wider dynamic range, with motion detection against double edges",
      "gst-stiffflop developers");
  gst_element_class_add_static_pad_template_with_gtype(element_class, &long_template,
                                                       GST_TYPE_VIDEO_AGGREGATOR_PAD);
  gst_element_class_add_static_pad_template_with_gtype(element_class, &short_template,
                                                       GST_TYPE_VIDEO_AGGREGATOR_PAD);
  gst_element_class_add_static_pad_template_with_gtype(element_class, &src_template,
                                                       GST_TYPE_AGGREGATOR_PAD);

  element_class->change_state = GST_DEBUG_FUNCPTR(gst_hdr_merge_change_state);
  agg_class->start = GST_DEBUG_FUNCPTR(gst_hdr_merge_start);
  agg_class->flush = GST_DEBUG_FUNCPTR(gst_hdr_merge_flush);
  agg_class->clip = GST_DEBUG_FUNCPTR(gst_hdr_merge_clip);
  agg_class->sink_event = GST_DEBUG_FUNCPTR(gst_hdr_merge_sink_event);
  agg_class->fixate_src_caps = GST_DEBUG_FUNCPTR(gst_hdr_merge_fixate_src_caps);
  vagg_class->create_output_buffer = GST_DEBUG_FUNCPTR(gst_hdr_merge_create_output_buffer);
  vagg_class->aggregate_frames = GST_DEBUG_FUNCPTR(gst_hdr_merge_aggregate_frames);

  gst_type_mark_as_plugin_api(GST_TYPE_HDR_MERGE_METHOD, (GstPluginAPIFlags)0);
  gst_type_mark_as_plugin_api(GST_TYPE_HDR_MERGE_MODE, (GstPluginAPIFlags)0);
}

static GstVideoAggregatorPad *make_pad(GstHdrMerge *self, const char *name) {
  GstPadTemplate *templ = gst_element_class_get_pad_template(GST_ELEMENT_GET_CLASS(self), name);
  GstVideoAggregatorPad *pad =
      GST_VIDEO_AGGREGATOR_PAD(g_object_new(GST_TYPE_VIDEO_AGGREGATOR_PAD, "name", name,
                                            "direction", GST_PAD_SINK, "template", templ, NULL));
  /* a stale frame is not repeated: once the output is past it, the pad counts as missing */
  g_object_set(pad, "max-last-buffer-repeat", (guint64)0, NULL);
  gst_element_add_pad(GST_ELEMENT(self), GST_PAD(pad));
  return pad;
}

static void gst_hdr_merge_init(GstHdrMerge *self) {
  self->impl = new HdrMergeImpl();
  g_mutex_init(&self->impl->hold_lock);
  self->method = DEFAULT_METHOD;
  self->mode = DEFAULT_MODE;
  self->deghost = DEFAULT_DEGHOST;
  self->max_offset = DEFAULT_MAX_OFFSET;
  self->long_pad = make_pad(self, "long");
  self->short_pad = make_pad(self, "short");
}
