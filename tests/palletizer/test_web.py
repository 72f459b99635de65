"""The live web view in a real browser: Debian's chromium, headless, driven by Playwright.

`palletizer web --emulator` runs in a subprocess (the cell served on loopback Modbus, the
page's HMI a Modbus client of it); the test loads the page, clicks Home and watches the
robot drawing move during the homing run and the homed flag come on, injects the e-stop from
the fault buttons and watches the alarm appear, as the contract names it.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

playwright = pytest.importorskip("playwright.sync_api")
CHROMIUM = "/usr/bin/chromium"
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking"]
START_TIMEOUT_S = 30.0  # hang guard only

pytestmark = pytest.mark.skipif(not Path(CHROMIUM).exists(), reason="needs Debian's chromium")


@pytest.fixture
def web_url() -> Iterator[str]:
    exe = shutil.which("palletizer")
    assert exe is not None, "the palletizer script is not installed"
    proc = subprocess.Popen(
        [exe, "web", "--emulator", "--speed", "40", "--port", "0", "--boxes", "2"],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout is not None
        deadline = time.monotonic() + START_TIMEOUT_S
        line = ""
        while "http://" not in line and time.monotonic() < deadline:
            line = proc.stdout.readline()
        m = re.search(r"http://[\d.]+:\d+/", line)
        assert m, f"no banner from palletizer web: {line!r}"
        yield m.group(0)
    finally:
        proc.terminate()
        proc.wait(10)


def test_page_homes_the_cell_moves_the_robot_and_shows_an_injected_fault(
    web_url: str, tmp_path: Path
) -> None:
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
        page = browser.new_page(viewport={"width": 1320, "height": 820})
        page.goto(web_url)
        page.wait_for_function("document.getElementById('conn').textContent === 'connected'")
        assert page.locator("#flag-st_homed").get_attribute("class") == "off"
        before = page.locator("#tool-top").get_attribute("cx")
        page.click("#btn-home")
        # the PLC counts the homing run's pulses (D110 follows D8340): the drawing moves
        page.wait_for_function(
            f"document.getElementById('tool-top').getAttribute('cx') !== '{before}'"
        )
        page.wait_for_selector("#flag-st_homed.on", timeout=60_000)
        assert page.locator("#pos-x").text_content() == "0"  # homed: x's current value is 0
        page.click("button.fault[data-name='estop']")
        page.wait_for_function(
            "document.getElementById('alarms').textContent.includes('emergency stop')"
        )
        assert page.locator("#flag-st_estop").get_attribute("class") == "on"
        assert "FC03 read D20..D117" in (page.locator("#log").text_content() or "")
        page.screenshot(path=str(tmp_path / "web.png"))
        browser.close()
    assert (tmp_path / "web.png").stat().st_size > 10_000
