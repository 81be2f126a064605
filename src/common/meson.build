sf_algo_sources += files(
  'camera_model.cpp',
)
