# Synthetic scene renderer (src/synth), armsynthsrc and the dataset exporter.
test_synth_geometry = executable('test_synth_geometry', 'test_synth_geometry.cpp',
  dependencies : [sf_algos_dep, gtest_dep])
test('synth-geometry', test_synth_geometry, env : sf_test_env, suite : 'synth', timeout : 60)

test_synth_render = executable('test_synth_render', 'test_synth_render.cpp',
  dependencies : [sf_algos_dep, gtest_dep])
test('synth-render', test_synth_render, env : sf_test_env, suite : 'synth', timeout : 120)

test_armsynthsrc = executable('test_armsynthsrc', 'test_armsynthsrc.cpp',
  include_directories : [config_inc],
  dependencies : sf_gst_test_deps + [gio_dep])
test('armsynthsrc', test_armsynthsrc, env : sf_test_env, suite : 'synth', timeout : 180)
