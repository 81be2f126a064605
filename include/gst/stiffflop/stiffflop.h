/* gst-stiffflop public API: include this one header. */
#pragma once

#include <gst/stiffflop/sf-detection-meta.h>
#include <gst/stiffflop/sf-truth-meta.h>
#include <gst/stiffflop/sf-meta-json.h>
#include <gst/stiffflop/sf-deviation-message.h>
