"""docs/modbus.md must hold exactly what protocols.modbus_map generates."""

from __future__ import annotations

import re
import socket
import subprocess
import sys
from pathlib import Path

from protocols.modbus_map import DOC_BEGIN, DOC_END, render_doc_section
from tests.helpers.e2e import read_line

DOC = Path(__file__).resolve().parents[2] / "docs" / "modbus.md"


def test_generated_section_matches_the_map() -> None:
    text = DOC.read_text(encoding="utf-8")
    assert text.count(DOC_BEGIN) == 1 and text.count(DOC_END) == 1
    section = text[text.index(DOC_BEGIN) : text.index(DOC_END) + len(DOC_END)]
    assert section == render_doc_section(), "regenerate with: python -m protocols.modbus_map"


def test_doc_names_every_function_code_in_the_prose() -> None:
    text = DOC.read_text(encoding="utf-8")
    prose = text[: text.index(DOC_BEGIN)]
    for code in ("01", "02", "03", "04", "05", "06", "0F", "10", "16", "17", "08", "11"):
        assert f" {code}" in prose or f"{code}," in prose, code


def test_the_python_example_serves_the_cell() -> None:
    """The page's Python block, run as written but on a free port: the cell answers FC11 in RUN."""
    text = DOC.read_text(encoding="utf-8")
    (code,) = re.findall(r"```python\n(.*?)```", text, flags=re.DOTALL)
    assert "port=5020" in code and "Cell()" in code
    code = code.replace("port=5020", "port=0")
    root = DOC.parents[1]
    proc = subprocess.Popen(
        [sys.executable, "-c", code], cwd=root, stdout=subprocess.PIPE, text=True
    )
    try:
        line = read_line(proc.stdout, 30)
        assert line, "the example did not start listening"
        host, port = re.findall(r"'([\d.]+)', (\d+)", line)[0]
        with socket.create_connection((host, int(port)), timeout=5) as sock:
            sock.sendall(bytes.fromhex("0001 0000 0002 01 11"))
            assert sock.recv(64) == bytes.fromhex("0001 0000 0005 01 11 02 F3 FF")  # RUN
    finally:
        proc.kill()
        proc.communicate()
