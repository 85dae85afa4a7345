"""The README's Python workflows run as printed, at small sizes: each ```python block of its
section "The workflows from Python", in the project folder's files, in a fresh namespace."""

import math
import re
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
SECTION = "## The workflows from Python"

#: Per block, the edits that make it small (each must apply exactly once).
SMALL = [
    [],
    [("n=1000", "n=6"), ("orbits=10", "orbits=2")],
    [("sample_s=60.0)", "sample_s=60.0, adam_steps=2, lbfgs_steps=0)")],
]


def _blocks():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    start = text.index(SECTION)
    end = text.index("\n## ", start + len(SECTION))
    return re.findall(r"```python\n(.*?)```", text[start:end], re.S)


def _run(i, tmp_path, monkeypatch):
    code = _blocks()[i]
    for old, new in SMALL[i]:
        assert code.count(old) == 1, f"README workflow {i}: {old!r} not found once"
        code = code.replace(old, new)
    for folder in ("fitting/data/", "examples/"):
        code = code.replace(f'"{folder}', f'"{ROOT / folder}/')
    monkeypatch.chdir(tmp_path)
    ns = {}
    exec(compile(code, f"README workflow {i}", "exec"), ns)  # noqa: S102
    return ns


def test_the_section_has_the_three_workflows():
    assert len(_blocks()) == len(SMALL) == 3


def test_fit_and_trace(tmp_path, monkeypatch):
    ns = _run(0, tmp_path, monkeypatch)
    assert (tmp_path / "my-curves.json").is_file()
    b = np.asarray(ns["traced"].b)
    assert b.shape == (200,) and np.all(np.isfinite(b))
    assert float(ns["fit"].table.b_tip) == pytest.approx(1.15 * ns["fit"].b_tip_g, rel=1e-12)  # eq. 6


@pytest.mark.slow
def test_sweep_settling_times(tmp_path, monkeypatch):
    ns = _run(1, tmp_path, monkeypatch)
    settling = np.asarray(ns["result"].members["settling_time_orbits"])
    assert settling.shape == (6,) and not np.any(np.isnan(settling))
    assert (tmp_path / "sweep-1000" / "summary.json").is_file()


@pytest.mark.slow
def test_calibrate_one_parameter(tmp_path, monkeypatch):
    ns = _run(2, tmp_path, monkeypatch)
    fitted = ns["fitted"]
    value, sigma = fitted.values["rod_moment_scale"], fitted.sigma["rod_moment_scale"]
    assert math.isfinite(value) and 0 < sigma < value
