"""Mutation testing of the physics modules with cosmic-ray (the ``dev`` extra): plant one small
bug at a time (an operator swapped, a number changed, a comparison turned) and see whether the
fast physics tests catch it.

    .venv/bin/pip install -e '.[test,dev]'
    git clone . /tmp/hystjax-mutants && cd /tmp/hystjax-mutants   # cosmic-ray edits files in place
    /path/to/.venv/bin/python tools/mutation.py --module hystjax/hysteresis.py --sample 50 --seed 11
    /path/to/.venv/bin/python tools/mutation.py --report

Run it in a clone: cosmic-ray writes each mutant into the source file, runs the tests, and puts
the file back. ``--sample N`` draws N mutants at random (seeded) from the module's, after
leaving out operators that make no sense on floating-point JAX code (bit and shift operators,
``%``, ``//``, ``~`` and ``not`` on numbers: every one of them fails at trace time, so they
would only inflate the score). A full module is several hundred mutants at 10-60 s each (a new
process imports JAX and compiles per mutant), so sample on a laptop and run everything on a
bigger machine (``--sample 0``).

``--report`` prints the score and every surviving mutant with its line and operator: kill each
with a test, or say why it is equivalent (it cannot change any result).

The test command per module is in :data:`TESTS`; the tests run in the order given, with ``-x``,
so a mutant dies at its first failing test.
"""

from __future__ import annotations

import argparse
import random
import re
import sqlite3
import subprocess
import sys
from pathlib import Path

PY = sys.executable
#: The fast tests that guard each physics module, cheapest and most discriminating first.
TESTS = {
    "hystjax/hysteresis.py": ["tests/test_tracer_properties.py",
                              "tests/test_oracles.py::test_parabolic_slide_of_eq_75_at_the_middle_of_a_branch",
                              "tests/test_hysteresis.py"],
    "hystjax/curves.py": ["tests/test_curves_file.py", "tests/test_major_loop_crossing.py"],
    "hystjax/simulator.py": ["tests/test_presets_and_simulate_cli.py::test_simulator_defaults_are_the_main_jobs_settings",
                             "tests/test_oracles.py", "tests/test_simulator.py"],
    "hystjax/orbit.py": ["tests/test_oracles.py", "tests/test_orbit_attitude.py"],
    "hystjax/geomag.py": ["tests/test_geomag.py", "tests/test_oracles.py"],
    "hystjax/attitude.py": ["tests/test_orbit_attitude.py", "tests/test_oracles.py"],
    "fitting/ge1964.py": ["tests/test_fitting_ge1964.py", "tests/test_major_loop_crossing.py"],
}
#: Operators left out: meaningless on floating-point arrays (they fail at trace time).
SKIP = re.compile(r"(RShift|LShift|BitXor|BitOr|BitAnd|_Mod|FloorDiv|Invert|UnaryOperator_\w+_Not)")


def _config(module: str) -> str:
    tests = " ".join(TESTS[module])
    return (f'[cosmic-ray]\nmodule-path = "{module}"\ntimeout = 600.0\nexcluded-modules = []\n'
            f'test-command = "{PY} -m pytest -x -q -p no:cacheprovider {tests}"\n\n'
            '[cosmic-ray.distributor]\nname = "local"\n')


def _session(module: str) -> tuple[Path, Path]:
    stem = Path(module).stem
    return Path(f"mutation-{stem}.toml"), Path(f"mutation-{stem}.sqlite")


def run(module: str, sample: int, seed: int) -> None:
    if not (Path(".git").exists() and Path(module).exists()):
        sys.exit("run this in a clone of the project (cosmic-ray edits the source in place)")
    config, db = _session(module)
    config.write_text(_config(module))
    db.unlink(missing_ok=True)
    subprocess.run([PY, "-m", "cosmic_ray.cli", "init", str(config), str(db)], check=True)
    con = sqlite3.connect(db)
    rows = con.execute("select job_id, operator_name from mutation_specs").fetchall()
    keep = [job for job, op in rows if not SKIP.search(op)]
    if sample:
        random.seed(seed)
        keep = random.sample(keep, min(sample, len(keep)))
    drop = [(job,) for job, _ in rows if job not in set(keep)]
    con.executemany("delete from mutation_specs where job_id = ?", drop)
    con.executemany("delete from work_items where job_id = ?", drop)
    con.commit()
    print(f"{module}: {len(rows)} mutants, {len(keep)} to run")
    subprocess.run([PY, "-m", "cosmic_ray.cli", "exec", str(config), str(db)], check=True)
    subprocess.run(["git", "checkout", "--", module], check=True)  # in case a run was cut short


def report() -> None:
    for db in sorted(Path(".").glob("mutation-*.sqlite")):
        con = sqlite3.connect(db)
        rows = con.execute(
            "select s.module_path, s.start_pos_row, s.operator_name, s.definition_name, r.test_outcome "
            "from mutation_specs s join work_results r on s.job_id = r.job_id "
            "order by s.start_pos_row").fetchall()
        killed = sum(r[4] == "KILLED" for r in rows)
        print(f"{db.stem}: {killed}/{len(rows)} killed ({100 * killed / max(len(rows), 1):.0f} %)")
        for module, line, op, where, outcome in rows:
            if outcome != "KILLED":
                print(f"  {outcome:9s} {module}:{line} {op} in {where}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--module", choices=sorted(TESTS), help="the module to mutate")
    ap.add_argument("--sample", type=int, default=50, help="mutants drawn at random (0: all)")
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--report", action="store_true", help="print the scores and the survivors")
    args = ap.parse_args()
    if args.report:
        report()
    elif args.module:
        run(args.module, args.sample, args.seed)
    else:
        ap.error("give --module or --report")


if __name__ == "__main__":
    main()
