# Specular highlight removal (despecular): one algorithm per file.
sf_algo_sources += files(
  'shen_cai.cpp',
  'miyazaki.cpp',
  'intensity_ratio.cpp',
  'core_inpaint.cpp',
  'white_objects.cpp',
  'sparse_components.cpp',
  'despecular.cpp',
  'row_kernels.cpp',
)
# The row kernels again for AVX2 (picked at run time when the CPU has it): a separate library
# because only this file may be compiled with -mavx2.
if host_machine.cpu_family() == 'x86_64' and meson.get_compiler('cpp').has_argument('-mavx2')
  sf_specular_avx2 = static_library('sf_specular_avx2', 'row_kernels_avx2.cpp',
    cpp_args : ['-mavx2', '-mfma', '-mf16c'],
    include_directories : include_directories('..'),
    dependencies : [opencv_dep],
    pic : true)
  sf_algo_deps += declare_dependency(link_with : sf_specular_avx2,
    compile_args : ['-DSF_HAVE_AVX2_KERNELS=1'])
  # And for AVX-512 (F, BW, DQ, VL, CD: OpenCV's 512-bit intrinsics need all five).
  sf_avx512_args = ['-mavx512f', '-mavx512bw', '-mavx512dq', '-mavx512vl', '-mavx512cd', '-mavx2',
    '-mfma', '-mf16c']
  if meson.get_compiler('cpp').has_multi_arguments(sf_avx512_args)
    sf_specular_avx512 = static_library('sf_specular_avx512', 'row_kernels_avx512.cpp',
      # GCC 12 warns inside its own avx512fintrin.h (the _mm512_undefined_* idiom): a known
      # false positive, silenced for this file only.
      cpp_args : sf_avx512_args + ['-Wno-maybe-uninitialized', '-Wno-uninitialized'],
      include_directories : include_directories('..'),
      dependencies : [opencv_dep],
      pic : true)
    sf_algo_deps += declare_dependency(link_with : sf_specular_avx512,
      compile_args : ['-DSF_HAVE_AVX512_KERNELS=1'])
  endif
endif
