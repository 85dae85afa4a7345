"""The ``hystjax`` command line: one module per command (:mod:`.simulate`, :mod:`.trace`,
:mod:`.check`, :mod:`.fit`, :mod:`.sweep`, :mod:`.calibrate`), each with ``add_parser(sub)`` and
``run(args)``, on top of the ``hystjax`` and ``fitting`` libraries.

    hystjax simulate [--preset NAME] [--orbits N] [--dt S] [--field dipole|axial-dipole|igrf]
                     [--field-degree N] [--gauss-file FILE] [--dipole-gauss G10,G11,H11]
                     [--no-earth-rotation] [--[no-]solar-pressure] [--[no-]aero] [--solar-flux F107]
                     [--rod-update report|stage]
                     [--tle FILE | --omm FILE] [--curves FILE] [--out DIR]
    hystjax trace CURVES.json FIELD.csv [-o OUT.csv] [--initial-direction up|down]
                  [--capacity N] [--plot PLOT.png]
    hystjax fit INPUT... --out CURVES.json [--format long|wpd|rig] [--h-unit U] [--b-unit U]
                [--demag D_M] [--stretch none|auto|F] [--joint] [--plot FIT.png]
    hystjax check CURVES.json
    hystjax sweep --preset NAME --n N --orbits K [--seed S] [--vary FIELD=DIST ...] [--out DIR]
    hystjax calibrate OBS.csv --fit NAME[=INITIAL[,LOWER,UPPER]] [--preset NAME] [--out DIR]

Bad input gives a one-line ``hystjax: error: ...`` message on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import importlib
import os

from ._common import fail

__all__ = ["main"]

#: The commands in the order ``hystjax --help`` lists them, each a module of this package.
COMMANDS = ("trace", "simulate", "fit", "check", "sweep", "calibrate")


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, like every other input error
        self.exit(2, f"hystjax: error: {message}\n")


def _command(name: str):
    return importlib.import_module(f"{__name__}.{name}")


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="hystjax",
        description="Magnetic hysteresis rod tracing (GE HYSTOR, 1964) in JAX.",
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name in COMMANDS:
        _command(name).add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status (0 ok, 1 failed run, 2 bad input)."""
    try:
        args = _build_parser().parse_args(argv)
    except SystemExit as exc:  # argparse has printed its one-line error (or --help)
        return exc.code if isinstance(exc.code, int) else 2
    from ..xla_cpu import prefer_cpu_flags

    prefer_cpu_flags()  # before JAX's first computation (see hystjax.xla_cpu)
    import jax

    jax.config.update("jax_enable_x64", True)
    _enable_compilation_cache(jax)

    from ..textfiles import InputFileError  # a curve table's, a field history's or a loop's

    try:
        return _command(args.command).run(args)
    except InputFileError as exc:
        return fail(str(exc))
    except OSError as exc:
        return fail(f"{exc.filename or ''}: {exc.strerror or exc}")
    except KeyboardInterrupt:
        return 130


def _enable_compilation_cache(jax) -> None:
    """Keep compiled programs between runs (XDG cache folder), so a second ``hystjax simulate``
    skips most of its compile time. HYSTJAX_NO_CACHE=1 turns this off."""
    if os.environ.get("HYSTJAX_NO_CACHE"):
        return
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    try:
        path = os.path.join(base, "hystjax", "jax")
        os.makedirs(path, exist_ok=True)
        jax.config.update("jax_compilation_cache_dir", path)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    except OSError:
        pass  # a read-only home: run without the cache
