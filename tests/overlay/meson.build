test('overlay-drawing',
  executable('test-overlay-drawing', 'test_overlay_drawing.cpp',
    dependencies : [sf_algos_dep, gtest_dep]),
  env : sf_test_env, suite : 'overlay', timeout : 60)

test('overlay-elements',
  executable('test-overlay-elements', 'test_overlay_elements.cpp',
    dependencies : sf_gst_test_deps),
  env : sf_test_env, suite : 'overlay', timeout : 120)

if get_option('benchmarks')
  benchmark('overlay-bench',
    executable('bench-overlay', 'bench_overlay.cpp', dependencies : [sf_algos_dep]),
    env : sf_test_env, suite : 'overlay', timeout : 300)
endif
