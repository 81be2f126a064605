# Python (PyGObject) tests, run with Debian's /usr/bin/python3.
if python3.found() and sf_gir.length() > 0
  test('python-introspection', python3,
    args : [files('test_introspection.py')],
    depends : [sf_gir, sf_plugin, sf_test_plugin],
    env : sf_test_env, suite : 'common', timeout : 60)
endif
