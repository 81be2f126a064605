/* The stiffflop plugin: registers every element that was built (see gst/meson.build). */
#ifdef HAVE_CONFIG_H
#include "config.h"
#endif

#include <gst/gst.h>

#define SF_DECLARE(e) GST_ELEMENT_REGISTER_DECLARE(e)
#ifdef SF_HAVE_METAJSON
SF_DECLARE(metajson);
#endif
#ifdef SF_HAVE_ARMSYNTHSRC
SF_DECLARE(armsynthsrc);
#endif
#ifdef SF_HAVE_DESPECULAR
SF_DECLARE(despecular);
#endif
#ifdef SF_HAVE_HDRMERGE
SF_DECLARE(hdrmerge);
#endif
#ifdef SF_HAVE_SVMDETECT
SF_DECLARE(svmdetect);
#endif
#ifdef SF_HAVE_RINGDETECT
SF_DECLARE(ringdetect);
#endif
#ifdef SF_HAVE_FRAMEXFORM
SF_DECLARE(framexform);
#endif
#ifdef SF_HAVE_DEVIATIONSINK
SF_DECLARE(deviationsink);
#endif
#ifdef SF_HAVE_DETECTOVERLAY
SF_DECLARE(detectoverlay);
#endif
#ifdef SF_HAVE_MODELVIEW
SF_DECLARE(modelview);
#endif

static gboolean plugin_init(GstPlugin *plugin) {
  gboolean ret = FALSE;
#ifdef SF_HAVE_METAJSON
  ret |= GST_ELEMENT_REGISTER(metajson, plugin);
#endif
#ifdef SF_HAVE_ARMSYNTHSRC
  ret |= GST_ELEMENT_REGISTER(armsynthsrc, plugin);
#endif
#ifdef SF_HAVE_DESPECULAR
  ret |= GST_ELEMENT_REGISTER(despecular, plugin);
#endif
#ifdef SF_HAVE_HDRMERGE
  ret |= GST_ELEMENT_REGISTER(hdrmerge, plugin);
#endif
#ifdef SF_HAVE_SVMDETECT
  ret |= GST_ELEMENT_REGISTER(svmdetect, plugin);
#endif
#ifdef SF_HAVE_RINGDETECT
  ret |= GST_ELEMENT_REGISTER(ringdetect, plugin);
#endif
#ifdef SF_HAVE_FRAMEXFORM
  ret |= GST_ELEMENT_REGISTER(framexform, plugin);
#endif
#ifdef SF_HAVE_DEVIATIONSINK
  ret |= GST_ELEMENT_REGISTER(deviationsink, plugin);
#endif
#ifdef SF_HAVE_DETECTOVERLAY
  ret |= GST_ELEMENT_REGISTER(detectoverlay, plugin);
#endif
#ifdef SF_HAVE_MODELVIEW
  ret |= GST_ELEMENT_REGISTER(modelview, plugin);
#endif
  return ret;
}

GST_PLUGIN_DEFINE(
    GST_VERSION_MAJOR, GST_VERSION_MINOR, stiffflop,
    "Vision observer for the STIFF-FLOP soft surgical arm: specular removal, HDR, arm and ring "
    "marker detection, registration into the arm base frame and deviation warnings",
    plugin_init, VERSION, GST_LICENSE, GST_PACKAGE_NAME, GST_PACKAGE_ORIGIN)
