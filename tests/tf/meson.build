# tf: transformation tree, pose sources, framexform.
test('tf-tree', executable('test_transform_tree', 'test_transform_tree.cpp',
    dependencies : [sf_algos_dep, gtest_dep]),
  env : sf_test_env, suite : 'tf', timeout : 60)

sf_pose_glue_test_deps = [sf_algos_dep, gtest_dep, gst_dep, json_glib_dep, gio_dep, sf_igtl_dep]
test('tf-pose-sources', executable('test_pose_sources', ['test_pose_sources.cpp'] + sf_pose_glue_sources,
    include_directories : [config_inc, include_directories('../../gst/common')],
    dependencies : sf_pose_glue_test_deps),
  env : sf_test_env, suite : 'tf', timeout : 90)

test('tf-framexform', executable('test_framexform', 'test_framexform.cpp',
    include_directories : [config_inc],
    dependencies : sf_gst_test_deps + [eigen_dep, gio_dep]),
  env : sf_test_env, suite : 'tf', timeout : 120)

if get_option('benchmarks')
  benchmark('tf-lookup', executable('bench_tf_lookup', 'bench_tf_lookup.cpp',
      dependencies : [sf_algos_dep]),
    suite : 'tf', timeout : 120)
endif

if get_option('tools')
  test('tf-tools', executable('test_tf_tools', 'test_tf_tools.cpp',
      dependencies : [sf_algos_dep, dependency('gtest', main : false), dependency('glib-2.0')]),
    args : [sf_handeye_exe, sf_locator_check_exe],
    env : sf_test_env, suite : 'tf', timeout : 90)
endif

if fs.exists(meson.project_source_root() / 'gst' / 'gstarmsynthsrc.cpp')
  test('tf-e2e-synth', executable('test_e2e_registration', 'test_e2e_registration.cpp',
      include_directories : [config_inc],
      dependencies : sf_gst_test_deps),
    env : sf_test_env, suite : 'tf', timeout : 180)
endif

# armsynthsrc's OpenIGTLink servers read by the igtl:// pose source and framexform.
if igtl_dep.found() and fs.exists(meson.project_source_root() / 'gst' / 'gstarmsynthsrc.cpp')
  test('tf-igtl-server', executable('test_igtl_server', ['test_igtl_server.cpp', '../../gst/common/sf-igtl-server.cpp'] +
      sf_pose_glue_sources,
      include_directories : [config_inc, include_directories('../../gst/common')],
      dependencies : sf_gst_test_deps + [sf_algos_dep, json_glib_dep, gio_dep, sf_igtl_dep]),
    env : sf_test_env, suite : 'tf', timeout : 90)
endif
