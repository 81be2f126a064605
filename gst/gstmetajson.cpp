/* gst-stiffflop
 *
 * SECTION:element-metajson
 * @title: metajson
 *
 * Writes the gst-stiffflop metadata of every buffer (detections and, when present, the
 * ground truth of armsynthsrc) as JSON Lines: one compact JSON object per frame and line, with
 * a schema version, the frame number, PTS and running time (schema: docs/metadata.md).
 * Buffers pass through untouched. Each line is flushed as it is written, so a crash loses at
 * most the frame being written.
 *
 * ## Example launch line
 * |[
 * gst-launch-1.0 armsynthsrc num-buffers=100 ! ringdetect ! metajson location=rings.jsonl !
 * fakesink
 * ]|
 */
#ifdef HAVE_CONFIG_H
#include "config.h"
#endif

#include <cerrno>
#include <cstdio>
#include <cstring>

#include <gst/base/gstbasetransform.h>
#include <gst/video/video.h>
#include <gst/stiffflop/stiffflop.h>

GST_DEBUG_CATEGORY_STATIC(gst_meta_json_debug);
#define GST_CAT_DEFAULT gst_meta_json_debug

#define GST_TYPE_META_JSON (gst_meta_json_get_type())
G_DECLARE_FINAL_TYPE(GstMetaJson, gst_meta_json, GST, META_JSON, GstBaseTransform)

struct _GstMetaJson {
  GstBaseTransform parent;

  /* properties (object lock) */
  gchar *location;
  gboolean empty_frames;
  gboolean crop_meta;

  /* streaming state */
  FILE *file;
  gboolean owns_file;
  gint64 frame_number;
  guint64 lines_written;
};

enum { PROP_0, PROP_LOCATION, PROP_EMPTY_FRAMES, PROP_CROP_META, PROP_LINES_WRITTEN };

#define DEFAULT_LOCATION "-"
#define DEFAULT_EMPTY_FRAMES TRUE
#define DEFAULT_CROP_META FALSE

G_DEFINE_TYPE_WITH_CODE(GstMetaJson, gst_meta_json, GST_TYPE_BASE_TRANSFORM,
                        GST_DEBUG_CATEGORY_INIT(gst_meta_json_debug, "metajson", 0,
                                                "stiffflop metadata to JSON Lines"));
GST_ELEMENT_REGISTER_DEFINE(metajson, "metajson", GST_RANK_NONE, GST_TYPE_META_JSON);

static GstStaticPadTemplate sink_template =
    GST_STATIC_PAD_TEMPLATE("sink", GST_PAD_SINK, GST_PAD_ALWAYS, GST_STATIC_CAPS_ANY);
static GstStaticPadTemplate src_template =
    GST_STATIC_PAD_TEMPLATE("src", GST_PAD_SRC, GST_PAD_ALWAYS, GST_STATIC_CAPS_ANY);

static void gst_meta_json_set_property(GObject *object, guint prop_id, const GValue *value,
                                       GParamSpec *pspec) {
  GstMetaJson *self = GST_META_JSON(object);
  GST_OBJECT_LOCK(self);
  switch (prop_id) {
  case PROP_LOCATION:
    if (self->file) {
      GST_OBJECT_UNLOCK(self);
      g_warning("metajson: location can only be changed in the NULL or READY state");
      return;
    }
    g_free(self->location);
    self->location = g_value_dup_string(value);
    break;
  case PROP_EMPTY_FRAMES:
    self->empty_frames = g_value_get_boolean(value);
    break;
  case PROP_CROP_META:
    self->crop_meta = g_value_get_boolean(value);
    break;
  default:
    G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec);
    break;
  }
  GST_OBJECT_UNLOCK(self);
}

static void gst_meta_json_get_property(GObject *object, guint prop_id, GValue *value,
                                       GParamSpec *pspec) {
  GstMetaJson *self = GST_META_JSON(object);
  GST_OBJECT_LOCK(self);
  switch (prop_id) {
  case PROP_LOCATION:
    g_value_set_string(value, self->location);
    break;
  case PROP_EMPTY_FRAMES:
    g_value_set_boolean(value, self->empty_frames);
    break;
  case PROP_CROP_META:
    g_value_set_boolean(value, self->crop_meta);
    break;
  case PROP_LINES_WRITTEN:
    g_value_set_uint64(value, self->lines_written);
    break;
  default:
    G_OBJECT_WARN_INVALID_PROPERTY_ID(object, prop_id, pspec);
    break;
  }
  GST_OBJECT_UNLOCK(self);
}

static gboolean gst_meta_json_start(GstBaseTransform *trans) {
  GstMetaJson *self = GST_META_JSON(trans);
  GST_OBJECT_LOCK(self);
  gchar *location = g_strdup(self->location);
  GST_OBJECT_UNLOCK(self);

  if (!location || !*location) {
    GST_ELEMENT_ERROR(self, RESOURCE, NOT_FOUND, ("No file name given for the JSON output."),
                      ("set the location property (a path, or - for standard output)"));
    g_free(location);
    return FALSE;
  }
  FILE *f;
  gboolean owns = TRUE;
  if (g_str_equal(location, "-")) {
    f = stdout;
    owns = FALSE;
  } else {
    f = fopen(location, "w");
  }
  if (!f) {
    GST_ELEMENT_ERROR(self, RESOURCE, OPEN_WRITE,
                      ("Could not open \"%s\" for writing: %s.", location, g_strerror(errno)),
                      (NULL));
    g_free(location);
    return FALSE;
  }
  g_free(location);
  GST_OBJECT_LOCK(self);
  self->file = f;
  self->owns_file = owns;
  self->frame_number = 0;
  self->lines_written = 0;
  GST_OBJECT_UNLOCK(self);
  return TRUE;
}

static gboolean gst_meta_json_stop(GstBaseTransform *trans) {
  GstMetaJson *self = GST_META_JSON(trans);
  GST_OBJECT_LOCK(self);
  FILE *f = self->file;
  gboolean owns = self->owns_file;
  self->file = NULL;
  GST_OBJECT_UNLOCK(self);
  if (f) {
    if (owns && fclose(f) != 0) {
      GST_ELEMENT_ERROR(self, RESOURCE, CLOSE,
                        ("Error closing the JSON output: %s.", g_strerror(errno)), (NULL));
      return FALSE;
    }
    if (!owns)
      fflush(f);
  }
  return TRUE;
}

static gboolean gst_meta_json_propose_allocation(GstBaseTransform *trans, GstQuery *decide_query,
                                                 GstQuery *query) {
  GstMetaJson *self = GST_META_JSON(trans);
  gboolean ret = GST_BASE_TRANSFORM_CLASS(gst_meta_json_parent_class)
                     ->propose_allocation(trans, decide_query, query);
  GST_OBJECT_LOCK(self);
  gboolean crop = self->crop_meta;
  GST_OBJECT_UNLOCK(self);
  if (crop) {
    /* We map coordinates through a crop meta ourselves, so an upstream videocrop may crop in
     * place and keep the detections. Downstream must then understand crop metas too. */
    if (!gst_query_find_allocation_meta(query, GST_VIDEO_META_API_TYPE, NULL))
      gst_query_add_allocation_meta(query, GST_VIDEO_META_API_TYPE, NULL);
    if (!gst_query_find_allocation_meta(query, GST_VIDEO_CROP_META_API_TYPE, NULL))
      gst_query_add_allocation_meta(query, GST_VIDEO_CROP_META_API_TYPE, NULL);
  }
  return ret;
}

static GstFlowReturn gst_meta_json_transform_ip(GstBaseTransform *trans, GstBuffer *buf) {
  GstMetaJson *self = GST_META_JSON(trans);

  GST_OBJECT_LOCK(self);
  const gboolean empty_frames = self->empty_frames;
  FILE *f = self->file;
  const gint64 n = self->frame_number++;
  GST_OBJECT_UNLOCK(self);

  if (!f)
    return GST_FLOW_FLUSHING;
  if (!empty_frames && !gst_buffer_get_sf_detection_meta(buf) && !gst_buffer_get_sf_truth_meta(buf))
    return GST_FLOW_OK;

  GstClockTime rt = GST_CLOCK_TIME_NONE;
  if (GST_BUFFER_PTS_IS_VALID(buf) && trans->segment.format == GST_FORMAT_TIME)
    rt = gst_segment_to_running_time(&trans->segment, GST_FORMAT_TIME, GST_BUFFER_PTS(buf));

  gchar *json = gst_sf_buffer_to_json(buf, n, rt);
  const size_t len = strlen(json);
  const bool ok = fwrite(json, 1, len, f) == len && fputc('\n', f) != EOF && fflush(f) == 0;
  g_free(json);
  if (!ok) {
    GST_ELEMENT_ERROR(self, RESOURCE, WRITE,
                      ("Could not write the JSON output: %s.", g_strerror(errno)), (NULL));
    return GST_FLOW_ERROR;
  }
  GST_OBJECT_LOCK(self);
  self->lines_written++;
  GST_OBJECT_UNLOCK(self);
  return GST_FLOW_OK;
}

static void gst_meta_json_finalize(GObject *object) {
  GstMetaJson *self = GST_META_JSON(object);
  g_free(self->location);
  G_OBJECT_CLASS(gst_meta_json_parent_class)->finalize(object);
}

static void gst_meta_json_class_init(GstMetaJsonClass *klass) {
  GObjectClass *gobject_class = G_OBJECT_CLASS(klass);
  GstElementClass *element_class = GST_ELEMENT_CLASS(klass);
  GstBaseTransformClass *trans_class = GST_BASE_TRANSFORM_CLASS(klass);

  gobject_class->set_property = gst_meta_json_set_property;
  gobject_class->get_property = gst_meta_json_get_property;
  gobject_class->finalize = gst_meta_json_finalize;

  g_object_class_install_property(
      gobject_class, PROP_LOCATION,
      g_param_spec_string(
          "location", "Location",
          "File to write the JSON Lines to (truncated at start), or - for standard output",
          DEFAULT_LOCATION,
          (GParamFlags)(G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS | GST_PARAM_MUTABLE_READY)));
  g_object_class_install_property(
      gobject_class, PROP_EMPTY_FRAMES,
      g_param_spec_boolean(
          "empty-frames", "Empty frames",
          "Also write a line (with \"detections\": null) for buffers that carry no stiffflop "
          "metadata, so line N is always frame N",
          DEFAULT_EMPTY_FRAMES,
          (GParamFlags)(G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS | GST_PARAM_MUTABLE_PLAYING)));
  g_object_class_install_property(
      gobject_class, PROP_CROP_META,
      g_param_spec_boolean(
          "crop-meta", "Crop meta",
          "Tell upstream that crop metas are understood, so that videocrop crops in place and "
          "keeps the detections (their pixel coordinates are then written relative to the crop). "
          "Enable only if everything downstream of metajson handles GstVideoCropMeta too",
          DEFAULT_CROP_META,
          (GParamFlags)(G_PARAM_READWRITE | G_PARAM_STATIC_STRINGS | GST_PARAM_MUTABLE_READY)));
  g_object_class_install_property(
      gobject_class, PROP_LINES_WRITTEN,
      g_param_spec_uint64("lines-written", "Lines written",
                          "Number of JSON lines written since the element started", 0, G_MAXUINT64,
                          0, (GParamFlags)(G_PARAM_READABLE | G_PARAM_STATIC_STRINGS)));

  gst_element_class_set_static_metadata(
      element_class, "Detection metadata to JSON Lines", "Filter/Metadata",
      "Writes the stiffflop detection and ground-truth metadata of every buffer as one JSON "
      "object per line and passes the buffer through unchanged",
      "gst-stiffflop developers");
  gst_element_class_add_static_pad_template(element_class, &sink_template);
  gst_element_class_add_static_pad_template(element_class, &src_template);

  trans_class->start = GST_DEBUG_FUNCPTR(gst_meta_json_start);
  trans_class->stop = GST_DEBUG_FUNCPTR(gst_meta_json_stop);
  trans_class->transform_ip = GST_DEBUG_FUNCPTR(gst_meta_json_transform_ip);
  trans_class->propose_allocation = GST_DEBUG_FUNCPTR(gst_meta_json_propose_allocation);
  trans_class->passthrough_on_same_caps = TRUE;
  trans_class->transform_ip_on_passthrough = TRUE;
}

static void gst_meta_json_init(GstMetaJson *self) {
  self->location = g_strdup(DEFAULT_LOCATION);
  self->empty_frames = DEFAULT_EMPTY_FRAMES;
  self->crop_meta = DEFAULT_CROP_META;
  gst_base_transform_set_passthrough(GST_BASE_TRANSFORM(self), TRUE);
}
