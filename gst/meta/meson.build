sf_meta_sources = files(
  'sf-detection-meta.cpp',
  'sf-truth-meta.cpp',
  'sf-meta-json.cpp',
  'sf-deviation-message.cpp',
)
sf_meta_lib = library('gststiffflop-' + api_version, sf_meta_sources,
  include_directories : [sf_public_inc, config_inc],
  dependencies : [gst_dep, gst_video_dep, json_glib_dep, m_dep],
  version : '0.1.0',
  soversion : '0',
  install : true)
sf_meta_dep = declare_dependency(link_with : sf_meta_lib,
  include_directories : sf_public_inc,
  dependencies : [gst_dep, gst_video_dep])

pkg = import('pkgconfig')
pkg.generate(sf_meta_lib,
  name : 'gststiffflop-' + api_version,
  description : 'gst-stiffflop detection and ground-truth metadata for GStreamer',
  subdirs : ['gstreamer-' + api_version],
  requires : ['gstreamer-1.0', 'gstreamer-video-1.0'],
  filebase : 'gststiffflop-' + api_version)

sf_gir = []
gir_dep = dependency('gobject-introspection-1.0', required : get_option('introspection'))
if gir_dep.found()
  gnome = import('gnome')
  sf_gir = gnome.generate_gir(sf_meta_lib,
    sources : sf_public_headers,
    namespace : 'StiffFlop',
    nsversion : api_version,
    identifier_prefix : 'GstSf',
    symbol_prefix : 'gst_sf',
    includes : ['Gst-1.0', 'GstVideo-1.0'],
    header : 'gst/stiffflop/stiffflop.h',
    # The scanner's dump program calls every *_get_type(); the meta API types register tags
    # with GStreamer, which needs gst_init() first (without it: GLib-GObject-CRITICAL
    # g_type_set_qdata quark != 0 in every build log). No registry or plugins are loaded.
    extra_args : ['--accept-unprefixed', '--quiet',
      '--add-init-section=extern void gst_init(gint*,gchar**);' +
      'g_setenv("GST_REGISTRY_1.0", "/nonexistent/gst-stiffflop-gir.reg", TRUE);' +
      'g_setenv("GST_PLUGIN_PATH_1_0", "", TRUE);' +
      'g_setenv("GST_PLUGIN_SYSTEM_PATH_1_0", "", TRUE);' +
      'gst_init(NULL,NULL);'],
    install : true)
endif
