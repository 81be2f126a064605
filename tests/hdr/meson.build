# hdr: algorithms (GoogleTest), the hdrmerge element (gst-check harnesses, pipelines) and the
# speed/quality benchmark.
sf_hdr_testlib = static_library('sf_hdr_testlib', 'exposure_pairs.cpp', 'mef_ssim.cpp',
  dependencies : [opencv_dep])
sf_hdr_testlib_dep = declare_dependency(link_with : sf_hdr_testlib,
  include_directories : include_directories('.'), dependencies : [opencv_dep])

test_hdr_algos = executable('test_hdr_algos', 'test_hdr_algos.cpp',
  dependencies : [sf_algos_dep, gtest_dep, sf_hdr_testlib_dep])
test('hdr-algos', test_hdr_algos, env : sf_test_env, suite : 'hdr', timeout : 120)

bench_hdrmerge = executable('bench_hdrmerge', 'bench_hdrmerge.cpp',
  dependencies : [sf_algos_dep, sf_hdr_testlib_dep])
benchmark('hdrmerge-bench', bench_hdrmerge, env : sf_test_env, suite : 'hdr', timeout : 600)

test_hdrmerge_element = executable('test_hdrmerge_element', 'test_hdrmerge_element.cpp',
  dependencies : sf_gst_test_deps + [sf_algos_dep, sf_hdr_testlib_dep])
test('hdrmerge-element', test_hdrmerge_element, env : sf_test_env, suite : 'hdr', timeout : 120,
  depends : [sf_plugin])

gst_app_dep = dependency('gstreamer-app-1.0', version : gst_req)
test_hdrmerge_pipeline = executable('test_hdrmerge_pipeline', 'test_hdrmerge_pipeline.cpp',
  dependencies : sf_gst_test_deps + [gst_app_dep, sf_hdr_testlib_dep])
test('hdrmerge-pipeline', test_hdrmerge_pipeline, env : sf_test_env, suite : 'hdr',
  timeout : 120, depends : [sf_plugin])
