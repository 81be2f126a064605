# The public metadata library (libgststiffflop-1.0.so): applications and other plugins link it.
subdir('meta')

# The plugin: one file per element. Elements are picked up when their file exists, so each
# subsystem can land on its own; plugin.cpp registers what was built.
sf_elements = ['metajson', 'armsynthsrc', 'despecular', 'hdrmerge', 'svmdetect',
  'ringdetect', 'framexform', 'deviationsink', 'detectoverlay', 'modelview']
sf_plugin_sources = ['plugin.cpp']
sf_plugin_args = []
sf_plugin_extra_deps = []
foreach e : sf_elements
  if fs.exists('gst' + e + '.cpp')
    sf_plugin_sources += 'gst' + e + '.cpp'
    sf_plugin_args += '-DSF_HAVE_' + e.to_upper() + '=1'
  endif
endforeach
# Shared element helpers (pose sources, calibration loading, ...) live in gst/common/.
subdir('common')

sf_plugin = library('gststiffflop', sf_plugin_sources,
  cpp_args : sf_plugin_args,
  include_directories : [config_inc],
  dependencies : [sf_meta_dep, sf_algos_dep, gst_dep, gst_base_dep, gst_video_dep, json_glib_dep,
    gio_dep] + sf_plugin_extra_deps,
  install : true,
  install_dir : plugins_install_dir)
sf_plugin_dir = meson.current_build_dir()
