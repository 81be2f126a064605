# fusion: control model vs. vision deviation, deviationsink.
test('fusion-deviation', executable('test_deviation', 'test_deviation.cpp',
    dependencies : [sf_algos_dep, gtest_dep]),
  env : sf_test_env, suite : 'fusion', timeout : 60)
