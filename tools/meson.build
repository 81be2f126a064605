# Command-line tools: each area adds its own in tools/<area>/meson.build.
foreach area : sf_areas
  if fs.is_dir(area)
    subdir(area)
  endif
endforeach
