"""Regenerate the embedded reference-curve tables in hystjax/data/ (see fitting/defaults.py).

    python tools/make_embedded_curves.py
"""

import os
import sys

import jax

jax.config.update("jax_enable_x64", True)

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, ".."))

import hystjax
from fitting import defaults

DATA = os.path.join(HERE, "..", "hystjax", "data")


def main():
    for name, make in defaults.EMBEDDED.items():
        table, provenance = make()
        path = os.path.join(DATA, f"{name}.json")
        hystjax.save_curves(path, table, provenance=provenance)
        findings = hystjax.check_curves(table)
        print(f"wrote {path}: tip {float(table.h_tip):.5g} Oe, {float(table.b_tip):.6g} G; "
              f"check_curves: {len(findings)} finding(s)")
        for line in findings:
            print("  -", line)


if __name__ == "__main__":
    main()
