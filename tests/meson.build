# Tests run from the build tree against the uninstalled plugin, with a private registry.
gtest_dep = dependency('gtest', main : true, required : true)
gmock_dep = dependency('gmock', required : false)
python3 = find_program('/usr/bin/python3', required : false)

sf_test_env = environment()
sf_test_env.set('GST_PLUGIN_PATH_1_0', sf_plugin_dir + ':' + meson.current_build_dir() / 'gst')
sf_test_env.set('GST_REGISTRY_1_0', meson.current_build_dir() / 'registry.bin')
sf_test_env.set('GST_REGISTRY_FORK', 'no')
sf_test_env.set('GST_DEBUG_NO_COLOR', '1')
sf_test_env.set('SF_SOURCE_DIR', meson.project_source_root())
sf_test_env.set('SF_BUILD_DIR', meson.project_build_root())
sf_test_env.set('SF_SHARED_DIR', meson.project_source_root() / '..' / 'shared')
sf_test_env.set('CK_DEFAULT_TIMEOUT', '120')
sf_test_env.set('LD_LIBRARY_PATH', meson.project_build_root() / 'gst' / 'meta')
sf_test_env.set('GI_TYPELIB_PATH', meson.project_build_root() / 'gst' / 'meta')

sf_gst_test_deps = [sf_meta_dep, gst_dep, gst_base_dep, gst_video_dep, gst_check_dep, json_glib_dep]

# Test-only plugin (elements that attach known metadata, etc.)
subdir('gst')

foreach area : sf_areas
  if fs.is_dir(area)
    subdir(area)
  endif
endforeach
if fs.is_dir('python')
  subdir('python')
endif
if fs.is_dir('pipelines')
  subdir('pipelines')
endif
