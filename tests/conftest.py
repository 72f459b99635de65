"""Suite-wide: pytester, for the tests of the installed pytest plugin (tests/palletizer/hil)."""

pytest_plugins = ["pytester"]
