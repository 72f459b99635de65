"""The docs follow the code: generated tables equal what the code declares, and the README's
commands are the ones the CLI has."""

from __future__ import annotations

import re
import subprocess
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


def _slug(heading: str) -> str:
    """The anchor a Markdown renderer (GitHub's rule) gives a heading."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def _repo_text_files() -> list[Path]:
    """The repository's own text files (tracked or new, not ignored), this test file aside."""
    out = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    kinds = {".py", ".md", ".il", ".toml", ".yml", ".yaml", ".txt", ""}
    me = Path(__file__).resolve()
    return [
        ROOT / p
        for p in out
        if Path(p).suffix in kinds and (ROOT / p).is_file() and (ROOT / p) != me
    ]


def test_every_cited_hardware_section_exists() -> None:
    page = (ROOT / "docs/hardware.md").read_text(encoding="utf-8")
    anchors = {_slug(h) for h in re.findall(r"^#+ (.*)$", page, re.M)}
    assert {"fx3u-devices", "fx3u-positioning", "fx2n-1pg", "mr-j4-a"} <= anchors
    cited: dict[str, set[str]] = {}
    for path in _repo_text_files():
        for anchor in re.findall(r"hardware\.md#([\w-]+)", path.read_text(encoding="utf-8")):
            cited.setdefault(anchor, set()).add(str(path.relative_to(ROOT)))
    assert len(cited) >= 5, "the code cites docs/hardware.md by section"
    missing = {a: sorted(files) for a, files in cited.items() if a not in anchors}
    assert not missing, f"cited sections missing from docs/hardware.md: {missing}"


def test_no_file_cites_a_source_outside_the_repository() -> None:
    for path in _repo_text_files():
        text = path.read_text(encoding="utf-8")
        rel = str(path.relative_to(ROOT))
        assert "/work/" not in text, f"{rel} cites a build machine's path"
        if rel != "CHANGELOG.md":
            for outside in ("HARDWARE.md", "ARCHITECTURE.md", "STYLE.md", "SUMMARY.md"):
                assert outside not in text, f"{rel} cites {outside}, a file outside the repository"


def test_every_path_the_docs_name_exists() -> None:
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    pattern = re.compile(
        r"`((?:cellspec|emulator|hmi|protocols|palletizer|tests|benchmarks|docs|scripts)"
        r"/[\w./-]*)`"
    )
    missing = []
    for page in pages:
        for path in pattern.findall(page.read_text(encoding="utf-8")):
            if not (ROOT / path.rstrip("/")).exists():
                missing.append(f"{page.name}: {path}")
    assert not missing, missing
