"""Variants of the joint fit on the surrogate data, judged on the same held-out histories as
benchmarks/bench_fitting.py: on how many of them each variant is better or worse than the
pipeline's table.

    python benchmarks/study_joint_variants.py [--quick]

Every variant starts from the report pipeline's table and is judged against the Preisach rod
response (fitting.validation.holdout_groups: 10 FORCs, 5 descending branches, 20 random
histories). Printed per variant: traced-B max / RMS (G) on the training set and on each held-out
group, and on how many of the 20 random histories the variant beats the pipeline (max, RMS).
Then the largest random-history error of each table and the tracer's branch there
(fitting.validation.worst_sample), and, curve by curve, the cosine between the training misfit's
descent direction and the gradient of the pipeline's largest error (+1: every descent step on
the training data raises that error). Takes about 10 minutes on 2 CPU cores (--quick: 4 variants).
"""

from __future__ import annotations

import argparse
import importlib.resources
import time

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np

import hystjax
from fitting import ge1964, joint, readers, surrogate, validation


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="only four variants")
    args = ap.parse_args()
    d_m = ge1964.D_M_REPORT
    source = importlib.resources.files("fitting") / "data" / "surrogate-al-8kg.csv"
    with importlib.resources.as_file(source) as path:
        loops = readers.read_long_csv(path)
    major = loops.major_ascending()
    h_i, b_tip = float(major.h_oe[-1]), float(major.b_g[-1])
    table = ge1964.build_table(major, loops.ascending(), h_tip_oe=h_i, b_tip_g=b_tip, d_m=d_m)
    train = validation.training_measurements(loops, d_m)
    model = surrogate.PreisachModel()
    groups = validation.holdout_groups(model, h_m_oe=h_i, d_m=d_m)
    # extra training histories, never held out: random histories of another seed, and the
    # shipped descending minor branch (ring data, demagnetisation-corrected)
    extra = validation.holdout_groups(model, h_m_oe=h_i, d_m=d_m, forc_levels=(), minor_levels=(),
                                      n_random=3, seed=1)["random histories"]
    minor = loops.descending()[0]
    he = ge1964.demag_correct(minor.h_oe, minor.b_g, d_m)
    rise = np.linspace(-float(table.h_tip), he[0], 100)
    minor_m = joint.history_measurement(np.concatenate([rise, he[1:]]),
                                        np.concatenate([np.full(rise.size - 1, np.nan), minor.b_g]),
                                        initial_increment=1.0, name="shipped minor branch")
    odd = (1, 3, 5, 7, 9)
    variants = {
        "joint (as shipped: L-BFGS 200, curves 1,3,5,7,9)": {},
        "L-BFGS 5 steps": {"lbfgs_steps": 5},
        "all curves 1-10 free": {"fit_curves": None},
        "+ 3 random training histories (seed 1)": {"extra": extra, "capacity": 64},
    }
    if not args.quick:
        variants.update({
            "L-BFGS 20 steps": {"lbfgs_steps": 20},
            "ridge prior 0.01": {"penalties": joint.Penalties(prior=0.01)},
            "ridge prior 1": {"penalties": joint.Penalties(prior=1.0)},
            "curves 1,2,3,5,7,9 free": {"fit_curves": (1, 2, 3, 5, 7, 9)},
            "curve 1 only": {"fit_curves": (1,)},
            "no end penalty": {"penalties": joint.Penalties(ends=0.0)},
            "+ 1 random training history (seed 1)": {"extra": extra[:1], "capacity": 64},
            "+ shipped minor branch": {"extra": [minor_m]},
            "Adam 1000 steps, no L-BFGS": {"steps": 1000, "lbfgs_steps": 0},
        })
    names = ["training", *groups]
    base_random = joint.traced_errors(table, groups["random histories"])

    def line(label, t):
        cells = [joint.traced_error(t, train)] + [joint.traced_error(t, g) for g in groups.values()]
        e = joint.traced_errors(t, groups["random histories"])
        wm = sum(y[0] < x[0] for x, y in zip(base_random, e, strict=True))
        wr = sum(y[1] < x[1] for x, y in zip(base_random, e, strict=True))
        print(f"{label:50s} " + "  ".join(f"{a:6.1f}/{b:5.1f}" for a, b in cells)
              + f"   {wm:2d}, {wr:2d} of {len(e)}", flush=True)

    print(f"{'variant':50s} " + "  ".join(f"{n[:13]:>12s}" for n in names) + "   random: beats pipeline (max, rms)")
    line("pipeline (ge1964.build_table)", table)
    shipped = None
    for label, kw in variants.items():
        kw = dict(kw)
        ms = train + list(kw.pop("extra", []))
        base = {"steps": 0, "lbfgs_steps": 200, "fit_curves": odd}
        base.update(kw)
        t0 = time.perf_counter()
        fitted, _ = joint.joint_fit(table, ms, **base)
        line(f"{label} [{time.perf_counter() - t0:.0f} s]", fitted)
        if shipped is None:
            shipped = fitted
    c0, c1 = np.asarray(table.coefficients), np.asarray(shipped.coefficients)
    for alpha in (0.25, 0.5):
        mixed = hystjax.ReferenceCurves.create(c0 + alpha * (c1 - c0), float(table.h_tip), float(table.b_tip))
        line(f"coefficients {alpha:.2f} of the way pipeline -> joint", mixed)
    print("\nlargest random-history error and the tracer's branch there:")
    for label, t in (("pipeline", table), ("joint", shipped)):
        print(f"  {label}: {validation.worst_sample(t, groups['random histories'])}")
    conflict(table, train, groups["random histories"])


def conflict(table, train, randoms) -> None:
    """Cosine, curve by curve, between the gradient of the training misfit (mean square traced-B
    error) and that of the pipeline's largest random-history error, with respect to the
    coefficients (in the scaled variable u = X / 2 H_tip; a0 and the top curve excluded): -1 means
    that a descent step on the training data raises that error, to first order."""
    import jax.numpy as jnp

    worst = validation.worst_sample(table, randoms)
    m = next(r for r in randoms if r.name == worst.measurement)
    h_tip, b_tip = jnp.asarray(float(table.h_tip)), jnp.asarray(float(table.b_tip))

    def tab(c):
        return hystjax.ReferenceCurves(coefficients=c, h_tip=h_tip, b_tip=b_tip)

    def sample_error(c):
        b = hystjax.trace(tab(c), jnp.asarray(m.fields_oe), initial_increment=m.initial_increment).b
        return b[worst.index] - m.b_g[worst.index]

    def training_misfit(c):
        total, count = 0.0, 0
        for t in train:
            b = hystjax.trace(tab(c), jnp.asarray(t.fields_oe), initial_increment=t.initial_increment).b
            ok = jnp.asarray(t.measured)
            total = total + jnp.sum(jnp.where(ok, b - jnp.asarray(np.nan_to_num(t.b_g)), 0.0) ** 2)
            count += int(t.measured.sum())
        return total / count

    c0 = jnp.asarray(table.coefficients)
    scale = (2.0 * float(table.h_tip)) ** np.arange(c0.shape[1])
    # descending the training misfit moves along -g_train; the sample's |error| grows along
    # sign(error) g_sample
    g_s = np.sign(worst.error_g) * np.asarray(jax.grad(sample_error)(c0)) / scale
    g_t = np.asarray(jax.grad(training_misfit)(c0)) / scale
    print(f"\ngradient conflict at the pipeline's table ({worst.measurement}, sample {worst.index}): "
          "cosine between -grad(training misfit) and grad(|error|), per curve")
    for k in range(c0.shape[0] - 1):
        a, b = -g_t[k, 1:], g_s[k, 1:]
        na, nb = np.linalg.norm(a), np.linalg.norm(b)
        if na > 0 and nb > 0:
            print(f"  curve {k + 1:2d}: {float(a @ b) / (na * nb):+.3f}  (|grad| training {na:.3g}, sample {nb:.3g})")


if __name__ == "__main__":
    main()
