# A test-only plugin: elements that attach known metadata so the real elements and the meta
# transforms can be tested through ordinary pipelines.
sf_test_plugin = library('gststiffflop-test', 'gstsfmetatest.cpp',
  include_directories : [config_inc],
  dependencies : [sf_meta_dep, gst_dep, gst_base_dep, gst_video_dep],
  install : false)
