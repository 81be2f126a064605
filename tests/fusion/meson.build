# fusion: control model vs. vision deviation, deviationsink.
test('fusion-deviation', executable('test_deviation', 'test_deviation.cpp',
    dependencies : [sf_algos_dep, gtest_dep]),
  env : sf_test_env, suite : 'fusion', timeout : 60)

test('fusion-deviationsink', executable('test_deviationsink', 'test_deviationsink.cpp',
    include_directories : [config_inc],
    dependencies : sf_gst_test_deps + [eigen_dep, dependency('gstreamer-app-1.0')]),
  env : sf_test_env, suite : 'fusion', timeout : 120)
