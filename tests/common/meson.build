# Foundation tests: camera model, metadata library, metajson, frame mapping.
test('camera-model',
  executable('test-camera-model', 'test_camera_model.cpp',
    dependencies : [sf_algos_dep, gtest_dep]),
  env : sf_test_env, suite : 'common', timeout : 60)

test('detection-meta',
  executable('test-detection-meta', 'test_detection_meta.cpp',
    dependencies : sf_gst_test_deps),
  env : sf_test_env, suite : 'common', timeout : 60)

test('metajson',
  executable('test-metajson', 'test_metajson.cpp',
    dependencies : sf_gst_test_deps),
  env : sf_test_env, suite : 'common', timeout : 120)

test('frame-mapping',
  executable('test-frame-mapping', 'test_frame_mapping.cpp',
    meson.project_source_root() / 'gst' / 'common' / 'sf-element-util.cpp',
    include_directories : include_directories('../../gst/common'),
    dependencies : sf_gst_test_deps + [sf_algos_dep, gtest_dep]),
  env : sf_test_env, suite : 'common', timeout : 60)

# docs/elements/*.md must match what gst-inspect-1.0 prints for the built elements. The pages
# describe the full build: without OpenIGTLink some properties do not exist, so no check there.
if python3.found() and igtl_dep.found()
  test('element-docs-current', python3,
    args : [meson.project_source_root() / 'scripts' / 'gen-element-docs.py', '--check',
      meson.project_build_root()],
    depends : [sf_plugin],
    env : sf_test_env, suite : 'common', timeout : 60)
endif

test('c-api',
  executable('test-c-api', 'test_c_api.c', dependencies : [sf_meta_dep, gst_dep, gst_video_dep]),
  env : sf_test_env, suite : 'common', timeout : 30)
