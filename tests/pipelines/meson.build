# The scripts in pipelines/, run with armsynthsrc in place of the hardware sources.
if python3.found()
  test('pipeline-scripts', python3, args : [files('test_pipelines.py')],
    depends : [sf_plugin], env : sf_test_env, suite : 'overlay', timeout : 300)
endif

# The README's first command, shortened (60 frames of 1280x720).
if python3.found()
  test('demo', python3, args : [files('test_demo.py')],
    depends : [sf_plugin], env : sf_test_env, suite : 'overlay', timeout : 600)
endif
