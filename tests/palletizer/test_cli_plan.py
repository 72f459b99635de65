"""`palletizer plan`: text, JSON (every number checkable) and the plot, in-process and as the
installed console script."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
from importlib import resources
from pathlib import Path

import pytest

from palletizer.cli import main


def test_plan_text(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plan", "--boxes", "2"]) == 0
    out = capsys.readouterr().out
    assert out.count("\nbox ") == 2
    assert "P1→P2" in out and "[grip]" in out and "[release]" in out
    assert "pick side: P→P2 direct would deviate 93.78 mm" in out


def test_plan_json_numbers_check_out(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plan", "--json", "--boxes", "3"]) == 0
    job = json.loads(capsys.readouterr().out)
    g, d = job["geometry"], job["divs"]
    assert d["x_div_pls_per_mm"] == 10000 / 20.0
    assert d["z_div_pls_per_rad"] == pytest.approx(10000 * 80 / (2 * math.pi))
    assert len(job["boxes"]) == 3
    for box in job["boxes"]:
        assert [p["name"] for p in box["points"]] == ["P", "P1", "P2", "Q2", "Q1", "Q"]
        for p in box["points"]:
            # recompute the reached point from the pulses and the JSON's own parameters
            t1 = p["pulses"]["z"] / d["z_div_pls_per_rad"]
            t2 = p["pulses"]["y"] / d["y_div_pls_per_rad"]
            rho = (
                p["pulses"]["x"] / d["x_div_pls_per_mm"]
                + g["rx_mm"]
                + g["r_mm"] * math.cos(t1)
                + g["rxy_mm"]
            )
            reached = [
                rho * math.cos(t2) - g["rxy_mm"],
                rho * math.sin(t2),
                g["r_mm"] * math.sin(t1) - g["rz_mm"],
            ]
            assert reached == pytest.approx(p["reached_mm"], abs=1e-9)
            assert math.dist(reached, p["target_mm"]) == pytest.approx(
                p["rounding_error_mm"], abs=1e-9
            )
            assert p["pulses"]["w"] == round(-t2 * d["w_div_pls_per_rad"])
        assert len(box["segments"]) == 10
        for seg in box["segments"]:
            lead = max(abs(m["delta_pls"]) for m in seg["moves"])
            t = lead / job["motion"]["f_max_hz"]
            for m in seg["moves"]:
                assert m["delta_pls"] != 0 and isinstance(m["freq_hz"], int)
                assert abs(m["freq_hz"] - abs(m["delta_pls"]) / t) <= 1  # eq. 18, whole Hz
            times = [abs(m["delta_pls"]) / m["freq_hz"] for m in seg["moves"]]
            assert seg["arrival_spread_s"] == pytest.approx(max(times) - min(times), abs=1e-12)


def test_plan_plot(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "plan.png"
    assert main(["plan", "--boxes", "9", "--plot", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert out.stat().st_size > 20_000


def test_plan_bad_config(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = resources.files("cellspec").joinpath("data", "cell.toml").read_text(encoding="utf-8")
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("lx_mm = 300.0", "lx_mm = 300.0\nlx = 1"), encoding="utf-8")
    assert main(["plan", "--config", str(bad)]) == 2
    err = capsys.readouterr().err
    assert f"{bad}:pallet.lx: value 1 breaks the rule: unknown key" in err


def test_plan_boxes_beyond_the_pattern(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plan", "--boxes", "30"]) == 2
    assert "boxes must be 1..27" in capsys.readouterr().err


@pytest.mark.skipif(shutil.which("palletizer") is None, reason="console script not installed")
@pytest.mark.e2e
def test_installed_console_script(tmp_path: Path) -> None:
    exe = shutil.which("palletizer")
    assert exe is not None
    done = subprocess.run([exe, "plan", "--json", "--boxes", "1"], capture_output=True,
                          text=True, timeout=60, check=False)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["boxes"][0]["number"] == 1
    bad = subprocess.run([exe, "plan", "--config", str(tmp_path / "missing.toml")],
                         capture_output=True, text=True, timeout=60, check=False)  # fmt: skip
    assert bad.returncode == 2 and "cannot read" in bad.stderr
