sf_algo_sources += files(
  'overlay_drawer.cpp',
  'scene_view.cpp',
  'spline.cpp',
)
