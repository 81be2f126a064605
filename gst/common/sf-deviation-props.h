/* The properties that configure a DeviationMonitor (control-model source, limits, lookup
 * rules), installed identically on every element that evaluates the deviation, so they read
 * and behave the same in deviationsink, detectoverlay and modelview. */
#pragma once

#include <glib-object.h>

#include "sf-deviation-monitor.h"

namespace sf {

/* Property values; guarded by the owning element's object lock. */
struct DeviationProps {
  std::string control;
  std::string control_stamp = "auto";
  gint64 control_latency = 0;
  std::string model_frame = "sf_base";
  double acceptable = 4.0, unacceptable = 8.0, hysteresis = 0.0;
  guint smoothing = 1;
  guint64 max_age = 200 * GST_MSECOND, max_gap = 500 * GST_MSECOND, tolerance = 5 * GST_MSECOND;
  guint64 max_wait = 20 * GST_MSECOND;
  double uncertainty_margin = 1.0;

  DeviationSettings settings() const;
  DeviationParams params() const;
};

/* Number of properties installDeviationProperties() installs. */
constexpr guint kDeviationPropCount = 13;

/* Installs the properties with ids first_id .. first_id + kDeviationPropCount - 1. */
/* @control_blurb replaces the blurb of "control" (an element may offer other ways to get poses). */
void installDeviationProperties(GObjectClass *klass, guint first_id,
                                const char *control_blurb = nullptr);
/* Handle a property id of that range (relative id = prop_id - first_id); false if not ours. */
bool setDeviationProperty(DeviationProps &p, guint rel_id, const GValue *value);
bool getDeviationProperty(const DeviationProps &p, guint rel_id, GValue *value);

/* An element's start(): reads @props under @element's object lock and starts @monitor; posts a
 * clear element error and returns FALSE when the control-model source cannot be opened. */
gboolean startDeviationMonitor(GstElement *element, const DeviationProps &props,
                               DeviationMonitor &monitor);

} // namespace sf
