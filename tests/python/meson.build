# Python (PyGObject) tests, run with Debian's /usr/bin/python3
