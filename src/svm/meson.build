sf_algo_sources += files(
  'patch_features.cpp',
  'svm_model.cpp',
  'patch_classifier.cpp',
  'svm_training.cpp',
  'tube_scene.cpp',
  'arm_branches.cpp',
  'arm_geometry.cpp',
  'arm_detector.cpp',
)
# With the project's scene renderer present: varied synthetic scenes for training/benchmarks.
if fs.is_dir(meson.project_source_root() / 'src' / 'synth')
  sf_algo_sources += files('synth_scenes.cpp')
  sf_algo_deps += declare_dependency(compile_args : ['-DSF_HAVE_SYNTH=1'])
endif
# Where the default model lives: installed data dir, and the source tree for uninstalled runs.
sf_svm_data_install_dir = get_option('prefix') / get_option('datadir') / 'gst-stiffflop' / 'svm'
sf_algo_deps += declare_dependency(compile_args : [
  '-DSF_SVM_DATADIR="' + sf_svm_data_install_dir + '"',
  '-DSF_SVM_SOURCE_DATADIR="' + meson.project_source_root() / 'data' / 'svm' + '"',
])
if fs.exists(meson.project_source_root() / 'data' / 'svm' / 'default-model.yml')
  install_data(meson.project_source_root() / 'data' / 'svm' / 'default-model.yml',
    install_dir : sf_svm_data_install_dir)
endif
