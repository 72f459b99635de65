"""Suite-wide markers.

- `e2e`: the test runs the installed `palletizer` script or a third-party client (mbpoll) in a
  subprocess against real loopback sockets. Every test under tests/e2e/ has it; other modules
  set `pytestmark = pytest.mark.e2e`. `scripts/test -m "not e2e"` is the fast lane; CI runs all.
- `pytester` is loaded for the tests of the installed pytest plugin (tests/palletizer/hil).
- `slow`: long soak or fuzz runs, skipped unless `--runslow` (their short versions run always).
"""

from __future__ import annotations

from pathlib import Path

import pytest

pytest_plugins = ["pytester"]

E2E_DIR = Path(__file__).parent / "e2e"


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--runslow", action="store_true", help="also run the tests marked slow")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    skip_slow = pytest.mark.skip(reason="slow: run with --runslow")
    for item in items:
        if E2E_DIR in Path(str(item.path)).parents:
            item.add_marker(pytest.mark.e2e)
        if "slow" in item.keywords and not config.getoption("--runslow"):
            item.add_marker(skip_slow)
