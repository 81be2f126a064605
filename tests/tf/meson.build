# tf: transformation tree, pose sources, framexform.
test('tf-tree', executable('test_transform_tree', 'test_transform_tree.cpp',
    dependencies : [sf_algos_dep, gtest_dep]),
  env : sf_test_env, suite : 'tf', timeout : 60)
