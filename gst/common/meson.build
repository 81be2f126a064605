# Helpers shared by several elements (no element registers here).
sf_plugin_sources += files(
  'sf-element-util.cpp',
  'sf-igtl-server.cpp', # empty without OpenIGTLink
)
# Pose sources and the transformation-tree configuration (framexform, deviationsink, tools).
sf_pose_glue_sources = files(
  'sf-pose-source.cpp',
  'sf-tree-config.cpp',
)
sf_plugin_sources += sf_pose_glue_sources
# Debian's OpenIGTLinkConfig.cmake (1.11) names its library without an imported target, so
# meson's cmake lookup yields the include directory only: add the library itself.
sf_igtl_dep = dependency('', required : false)
if igtl_dep.found()
  sf_igtl_dep = declare_dependency(dependencies : [igtl_dep,
    meson.get_compiler('cpp').find_library('OpenIGTLink', dirs : ['/usr/lib'])])
  sf_plugin_extra_deps += sf_igtl_dep
endif
# The deviation between control model and detections, shared by deviationsink, detectoverlay and
# modelview, and the properties that configure it.
sf_plugin_sources += files(
  'sf-deviation-monitor.cpp',
  'sf-deviation-props.cpp',
)
