sf_algo_sources += files(
  'exposure_fusion.cpp',
  'fusion_kernels.cpp',
  'hdr_merge.cpp',
  'hsv_merge.cpp',
  'pair_analysis.cpp',
)
# The fusion row kernels again for AVX2 (picked at run time when the CPU has it): a separate
# library because only this file may be compiled with -mavx2.
if host_machine.cpu_family() == 'x86_64' and meson.get_compiler('cpp').has_argument('-mavx2')
  sf_hdr_avx2 = static_library('sf_hdr_avx2', 'fusion_kernels_avx2.cpp',
    cpp_args : ['-mavx2', '-mfma'],
    include_directories : include_directories('..'),
    dependencies : [opencv_dep],
    pic : true)
  sf_algo_deps += declare_dependency(link_with : sf_hdr_avx2,
    compile_args : ['-DSF_HAVE_HDR_AVX2_KERNELS=1'])
endif
