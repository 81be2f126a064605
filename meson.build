project('gst-stiffflop', 'c', 'cpp',
  version : '0.1.0',
  license : 'LGPL-2.1-or-later',
  meson_version : '>= 1.0.0',
  default_options : ['cpp_std=c++17', 'c_std=gnu11', 'warning_level=2', 'buildtype=debugoptimized'])

api_version = '1.0'
gst_req = '>= 1.22.0'

gst_dep = dependency('gstreamer-1.0', version : gst_req)
gst_base_dep = dependency('gstreamer-base-1.0', version : gst_req)
gst_video_dep = dependency('gstreamer-video-1.0', version : gst_req)
gst_check_dep = dependency('gstreamer-check-1.0', version : gst_req, required : get_option('tests'))
json_glib_dep = dependency('json-glib-1.0', version : '>= 1.6')
gio_dep = dependency('gio-2.0')
opencv_dep = dependency('opencv4', version : '>= 4.5')
eigen_dep = dependency('eigen3', version : '>= 3.3')
thread_dep = dependency('threads')
m_dep = meson.get_compiler('cpp').find_library('m', required : false)

# OpenIGTLink ships CMake config only on Debian; find it through cmake.
igtl_dep = dependency('OpenIGTLink', method : 'cmake', required : get_option('igtl'))

plugins_install_dir = get_option('libdir') / 'gstreamer-1.0'

cdata = configuration_data()
cdata.set_quoted('PACKAGE', 'gst-stiffflop')
cdata.set_quoted('VERSION', meson.project_version())
cdata.set_quoted('GST_LICENSE', 'LGPL')
cdata.set_quoted('GST_PACKAGE_NAME', 'gst-stiffflop')
cdata.set_quoted('GST_PACKAGE_ORIGIN', 'https://github.com/stiff-flop/gst-stiffflop')
cdata.set_quoted('GST_API_VERSION', api_version)
cdata.set_quoted('SF_SOURCE_DIR', meson.project_source_root())
cdata.set10('HAVE_IGTL', igtl_dep.found())
configure_file(output : 'config.h', configuration : cdata)
config_inc = include_directories('.')

add_project_arguments('-DHAVE_CONFIG_H', '-DG_LOG_DOMAIN="stiffflop"', language : ['c', 'cpp'])

fs = import('fs')

# Subsystems ("areas"): each owns src/<area>/, tests/<area>/ and tools/<area>/ (when present)
# and appends to the lists below, so the pieces can grow independently.
sf_areas = ['common', 'synth', 'ring', 'specular', 'hdr', 'svm', 'tf', 'fusion', 'overlay']

subdir('include')
subdir('src')
subdir('gst')
if get_option('tools')
  subdir('tools')
endif
if get_option('tests')
  subdir('tests')
endif
