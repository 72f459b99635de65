"""The docs follow the code: generated tables equal what the code declares, and the README's
commands are the ones the CLI has."""

from __future__ import annotations

import re
from pathlib import Path

from emulator.cell import default_program
from palletizer.cli import build_parser
from protocols import contract, contract_doc

ROOT = Path(__file__).resolve().parent.parent


def _generated(path: Path, begin: str, end: str) -> str:
    text = path.read_text(encoding="utf-8")
    assert begin in text and end in text, f"{path} lost its generated-section markers"
    return text[text.index(begin) : text.index(end) + len(end)]


def test_register_map_page_equals_the_contract() -> None:
    page = _generated(ROOT / "docs/register-map.md", contract_doc.DOC_BEGIN, contract_doc.DOC_END)
    assert page == contract_doc.render(), "run: python -m protocols.contract_doc"


def test_every_contract_device_is_used_by_the_shipped_program() -> None:
    program = default_program()
    code = "\n".join(line.split(";", 1)[0] for line in program.splitlines())
    words = set(re.findall(r"\b[A-Z]+\d+\b", code))
    for entry in contract.ENTRIES:
        assert entry.device in words, f"{entry.name} ({entry.device}) is not in palletizer.il"


def test_readme_names_the_two_fresh_machine_commands_and_real_subcommands() -> None:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert "pip install -e . && palletizer demo" in readme
    assert "scripts/test" in readme
    ci = (ROOT / ".ci/run").read_text(encoding="utf-8")
    assert "scripts/test" in ci, ".ci/run must call the README's test command"
    commands = set(build_parser()._subparsers._group_actions[0].choices)  # type: ignore[union-attr]
    used = set(re.findall(r"^palletizer (\w+)", readme, flags=re.MULTILINE))
    assert used, "the README's tour shows no palletizer command"
    assert used <= commands, f"README mentions unknown subcommands {used - commands}"
