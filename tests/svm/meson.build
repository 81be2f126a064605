test_svm_algos = executable('test_svm_algos', 'test_svm_algos.cpp',
  dependencies : [sf_algos_dep, gtest_dep])
test('svm-algos', test_svm_algos, env : sf_test_env, suite : 'svm', timeout : 240,
  depends : get_option('tools') ? [sf_svm_train] : [])

if get_option('benchmarks')
  bench_svmdetect = executable('bench_svmdetect', 'bench_svmdetect.cpp',
    dependencies : [sf_algos_dep])
  sf_svm_bench_scenes = fs.is_dir(meson.project_source_root() / 'src' / 'synth') ? 'synth' : 'tube'
  benchmark('svmdetect-bench', bench_svmdetect,
    args : ['--frames', '10', '--train20', '--scenes', sf_svm_bench_scenes],
    env : sf_test_env, suite : 'svm', timeout : 1200)
  benchmark('svmdetect-bench-tube', bench_svmdetect, args : ['--frames', '10', '--scenes', 'tube'],
    env : sf_test_env, suite : 'svm', timeout : 600)
endif

test_svmdetect_element = executable('test_svmdetect_element', 'test_svmdetect_element.cpp',
  dependencies : [sf_algos_dep, gtest_dep] + sf_gst_test_deps)
test('svmdetect-element', test_svmdetect_element, env : sf_test_env, suite : 'svm',
  timeout : 120)
