# tf tools: hand-eye calibration and the locator geometry check.
sf_tf_tool_deps = [sf_algos_dep, gst_dep, json_glib_dep, gio_dep, sf_igtl_dep]
sf_handeye_exe = executable('sf-handeye', ['sf-handeye.cpp'] + sf_pose_glue_sources,
  include_directories : [config_inc, include_directories('../../gst/common')],
  dependencies : sf_tf_tool_deps, install : true)
sf_locator_check_exe = executable('sf-locator-check', ['sf-locator-check.cpp'] + sf_pose_glue_sources,
  include_directories : [config_inc, include_directories('../../gst/common')],
  dependencies : sf_tf_tool_deps, install : true)
