# Helpers shared by several elements (no element registers here).
sf_plugin_sources += files(
  'sf-element-util.cpp',
)
