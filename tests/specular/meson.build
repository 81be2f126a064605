# despecular: algorithm unit tests, element tests, benchmark.
specular_test_common = files('baseline_opencv.cpp')

bench_despecular = executable('bench_despecular',
  'bench_despecular.cpp', specular_test_common,
  dependencies : [sf_algos_dep],
  install : false)
benchmark('despecular', bench_despecular,
  args : [meson.project_source_root() / '..' / 'shared' / 'data' / 'sihr-shen',
    meson.project_source_root() / 'data' / 'svm' / 'default-model.yml'],
  suite : 'specular', env : sf_test_env, timeout : 600)

test_specular_algos = executable('test_specular_algos', 'test_specular_algos.cpp',
  dependencies : [sf_algos_dep, gtest_dep],
  install : false)
test('specular-algos', test_specular_algos, suite : 'specular', env : sf_test_env, timeout : 120)

test_gstdespecular = executable('test_gstdespecular', 'test_gstdespecular.cpp',
  dependencies : sf_gst_test_deps + [opencv_dep],
  install : false)
test('gst-despecular', test_gstdespecular, suite : 'specular', env : sf_test_env, timeout : 120)

# The same unit tests with the portable (non-AVX2) row kernels forced, and with AVX2 (not
# AVX-512) forced, so that every copy the dispatcher may pick is tested on an AVX-512 machine.
sf_test_env_baseline_kernels = sf_test_env
sf_test_env_baseline_kernels.set('SF_SPECULAR_KERNELS', 'baseline')
test('specular-algos-baseline-kernels', test_specular_algos, suite : 'specular',
  env : sf_test_env_baseline_kernels, timeout : 120)
sf_test_env_avx2_kernels = sf_test_env
sf_test_env_avx2_kernels.set('SF_SPECULAR_KERNELS', 'avx2')
test('specular-algos-avx2-kernels', test_specular_algos, suite : 'specular',
  env : sf_test_env_avx2_kernels, timeout : 120)
