"""Test helper: check a notebook's nbformat-4 structure and execute its code cells the way a user
runs it: twice in a row, in the same folder.

The code cells are run in order in one fresh namespace per run, in a temporary folder that plays
the notebook's own folder, with the matplotlib Agg backend and the small-size switch
HYSTJAX_NOTEBOOK_SMALL=1; no Jupyter needed. Like Jupyter, a cell whose last statement is an
expression *displays* its value, and ``display(obj)`` displays ``obj``; what each cell displays
is recorded, so a test can check that every figure shows inline.

After each run every file the notebook wrote must lie under ``output/`` (``notebooks/output/`` is
ignored by git, so a user's runs leave no untracked files), and the second run must write the
same files as the first.
"""

from __future__ import annotations

import ast
import json
from pathlib import Path

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"

#: The folder, relative to the notebook's, that notebooks write into (git-ignored).
OUTPUT = "output"


def load(name: str) -> dict:
    with open(NOTEBOOKS / name, encoding="utf-8") as fh:
        return json.load(fh)


def assert_nbformat_4(name: str) -> None:
    """nbformat 4.5 structure: cell types, list-of-str sources, unique cell ids, no outputs."""
    nb = load(name)
    assert nb["nbformat"] == 4 and nb["nbformat_minor"] >= 5, "cell ids need nbformat 4.5"
    assert isinstance(nb["metadata"], dict) and nb["cells"]
    ids = [cell.get("id") for cell in nb["cells"]]
    assert all(isinstance(i, str) and i for i in ids), "every cell needs an id"
    assert len(set(ids)) == len(ids), "cell ids must be unique"
    for cell in nb["cells"]:
        assert cell["cell_type"] in ("markdown", "code")
        assert isinstance(cell["source"], list) and all(isinstance(s, str) for s in cell["source"])
        assert isinstance(cell["metadata"], dict)
        if cell["cell_type"] == "code":
            assert cell["outputs"] == [] and "execution_count" in cell


class Run(dict):
    """The namespace of the last run, with ``displayed``: {cell index: [displayed objects]} and
    ``folder``: the folder it ran in (the notebook's relative paths start there)."""

    displayed: dict
    folder: Path


def _exec_cell(source: str, filename: str, namespace: dict, shown: list) -> None:
    tree = ast.parse(source, filename)
    last = tree.body[-1] if tree.body else None
    if isinstance(last, ast.Expr):
        body = ast.Module(body=tree.body[:-1], type_ignores=[])
        exec(compile(body, filename, "exec"), namespace)
        value = eval(compile(ast.Expression(last.value), filename, "eval"), namespace)
        if value is not None:
            shown.append(value)
    else:
        exec(compile(tree, filename, "exec"), namespace)


def _files(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file()}


def run(name: str, tmp_path, monkeypatch, *, times: int = 2) -> Run:
    """Execute the notebook's code cells ``times`` times in ``tmp_path``; returns the last run's
    namespace (a :class:`Run`, with what each cell displayed)."""
    import matplotlib

    matplotlib.use("Agg")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.setenv("HYSTJAX_NOTEBOOK_SMALL", "1")
    monkeypatch.chdir(tmp_path)
    before = _files(tmp_path)
    cells = load(name)["cells"]
    written = None
    for attempt in range(times):
        namespace = Run(__name__="__notebook__")
        namespace.displayed = {}
        for i, cell in enumerate(cells):
            if cell["cell_type"] != "code":
                continue
            shown = namespace.displayed.setdefault(i, [])
            namespace["display"] = shown.append
            _exec_cell("".join(cell["source"]), f"{name}[{i}]", namespace, shown)
        files = _files(tmp_path) - before
        stray = sorted(f for f in files if not f.startswith(OUTPUT + "/"))
        assert not stray, f"{name} (run {attempt + 1}) wrote outside {OUTPUT}/: {stray}"
        assert written is None or files == written, (
            f"{name}: the second run wrote other files: {sorted(files ^ written)}")
        written = files
    namespace.folder = Path(tmp_path)
    return namespace


def run_once_per_module(name: str, tmp_path_factory) -> Run:
    """:func:`run` in a fresh folder with its own monkeypatch, for a module-scoped fixture."""
    import pytest

    folder = tmp_path_factory.mktemp(Path(name).stem + "-notebook")
    with pytest.MonkeyPatch.context() as monkeypatch:
        return run(name, folder, monkeypatch)


def figures(run: Run) -> dict:
    """{cell index: [matplotlib Figures the cell displayed]}, cells without any left out."""
    from matplotlib.figure import Figure

    out = {}
    for i, shown in run.displayed.items():
        figs = [x for x in shown if isinstance(x, Figure)]
        if figs:
            out[i] = figs
    return out
