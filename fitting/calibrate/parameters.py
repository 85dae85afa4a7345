"""Calibration parameters: their names and units, bounds by reparametrisation, and SimParams.

The trainable parameters (:data:`PARAMETERS`) are a pytree (a dict of scalars) separate from the
static settings. Each is bounded by reparametrisation (:class:`Parameter`): the optimiser moves a
free coordinate u and the physical value is

    lower and upper bound:  value = lower + (upper - lower) sigmoid(u)
    lower bound only:       value = lower + exp(u)        (e.g. a positive scale: log)
    upper bound only:       value = upper - exp(u)
    no bound:               value = initial + scale u

:func:`apply_parameters` sets physical values on a :class:`hystjax.simulator.SimParams`. The rod
moment is ``rod_moment_per_gauss x B``, so ``rod_moment_scale`` and ``flux_stretch`` (B scaled by
F) change the simulation identically.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

import jax
import jax.numpy as jnp

from hystjax.curves import ReferenceCurves
from hystjax.simulator import SimParams

_AXES = ("x", "y", "z")
_INERTIA_INDEX = {"xx": (0, 0), "yy": (1, 1), "zz": (2, 2), "xy": (0, 1), "xz": (0, 2), "yz": (1, 2)}

#: Name -> (unit, description) of every parameter :func:`calibrate` can fit.
PARAMETERS = {
    "rod_moment_scale": ("1", "factor on every rod's moment constant (A m^2/G): effective volume x pole factor"),
    "flux_stretch": ("1", "F: the rods trace F B(H) (table's B axis and tip stretched)"),
    "field_stretch": ("1", "S: the rods trace B(H / S) (table's H axis and tip stretched; loop S times wider)"),
    **{f"residual_moment_{a}": ("A m^2", f"residual (magnet) moment along body {a}") for a in _AXES},
    **{f"inertia_{k}": ("kg m^2", f"inertia tensor element I_{k} (symmetric)") for k in _INERTIA_INDEX},
}

#: Parameters that are positive by nature: bounded below by 0 (log parametrisation) by default.
_POSITIVE = {"rod_moment_scale", "flux_stretch", "field_stretch", "inertia_xx", "inertia_yy", "inertia_zz"}


@dataclasses.dataclass(frozen=True)
class Parameter:
    """One trainable parameter and its bounds (in the unit of :data:`PARAMETERS`).

    Attributes:
        name: a key of :data:`PARAMETERS`.
        initial: starting value.
        lower, upper: bounds (None: unbounded on that side); the starting value must lie
            strictly inside.
        scale: for an unbounded parameter, the value change per unit of the free coordinate
            (default: |initial|, or 1 if that is 0).
    """

    name: str
    initial: float
    lower: float | None = None
    upper: float | None = None
    scale: float | None = None

    def __post_init__(self):
        if self.name not in PARAMETERS:
            raise ValueError(f"unknown parameter {self.name!r}: expected one of {', '.join(PARAMETERS)}")
        for field in ("initial", "lower", "upper", "scale"):
            v = getattr(self, field)
            if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise ValueError(f"parameter {self.name}: {field} must be a finite number, got {v!r}")
        lo, hi, x = self.lower, self.upper, self.initial
        if (lo is not None and not x > lo) or (hi is not None and not x < hi):
            raise ValueError(f"parameter {self.name}: initial value {x:g} is not strictly inside "
                             f"the bounds ({lo}, {hi})")
        if self.scale is not None and not self.scale > 0:
            raise ValueError(f"parameter {self.name}: scale must be positive, got {self.scale!r}")

    @property
    def transform(self) -> str:
        """``"sigmoid"``, ``"log"``, ``"neglog"`` or ``"affine"`` (see the module docstring)."""
        if self.lower is not None and self.upper is not None:
            return "sigmoid"
        if self.lower is not None:
            return "log"
        if self.upper is not None:
            return "neglog"
        return "affine"

    def _scale(self) -> float:
        return self.scale if self.scale is not None else (abs(self.initial) or 1.0)

    def to_value(self, u):
        """Physical value of the free coordinate ``u`` (traceable)."""
        t = self.transform
        if t == "sigmoid":
            return self.lower + (self.upper - self.lower) * jax.nn.sigmoid(u)
        if t == "log":
            return self.lower + jnp.exp(u)
        if t == "neglog":
            return self.upper - jnp.exp(u)
        return self.initial + self._scale() * u

    def to_free(self, value: float) -> float:
        """Free coordinate of a physical value (host float)."""
        t, x = self.transform, float(value)
        if t == "sigmoid":
            p = (x - self.lower) / (self.upper - self.lower)
            return math.log(p / (1.0 - p))
        if t == "log":
            return math.log(x - self.lower)
        if t == "neglog":
            return math.log(self.upper - x)
        return (x - self.initial) / self._scale()


def _base_value(params: SimParams, name: str) -> float:
    sc = params.spacecraft
    if name in ("rod_moment_scale", "flux_stretch", "field_stretch"):
        return 1.0
    if name.startswith("residual_moment_"):
        return float(sc.residual_moment[_AXES.index(name[-1])])
    return float(sc.inertia[_INERTIA_INDEX[name[len("inertia_"):]]])


def parameter(params: SimParams, name: str, *, initial: float | None = None, lower=None, upper=None,
              scale=None) -> Parameter:
    """A :class:`Parameter` with the defaults for ``name``: the starting value from ``params``
    (1 for the scale factors), and a lower bound of 0 for positive quantities (scale factors,
    diagonal inertia) unless bounds are given."""
    if name not in PARAMETERS:
        raise ValueError(f"unknown parameter {name!r}: expected one of {', '.join(PARAMETERS)}")
    x0 = _base_value(params, name) if initial is None else float(initial)
    if lower is None and upper is None and name in _POSITIVE:
        lower = 0.0
    return Parameter(name, x0, lower, upper, scale)


def apply_parameters(params: SimParams, values: Mapping[str, jax.Array]) -> SimParams:
    """``params`` with the named values set (traceable; see :data:`PARAMETERS`). The scale
    factors multiply the base values; the moment and inertia elements replace them."""
    sc = params.spacecraft
    per_gauss, curves = sc.rod_moment_per_gauss, sc.curves
    moment, inertia = sc.residual_moment, sc.inertia
    for name, v in values.items():
        if name == "rod_moment_scale":
            per_gauss = per_gauss * v
        elif name == "flux_stretch":
            curves = ReferenceCurves(curves.coefficients * v, curves.h_tip, curves.b_tip * v)
        elif name == "field_stretch":
            j = jnp.arange(curves.coefficients.shape[1])
            curves = ReferenceCurves(curves.coefficients / v**j, curves.h_tip * v, curves.b_tip)
        elif name.startswith("residual_moment_"):
            moment = moment.at[_AXES.index(name[-1])].set(v)
        elif name.startswith("inertia_"):
            i, k = _INERTIA_INDEX[name[len("inertia_"):]]
            inertia = inertia.at[i, k].set(v).at[k, i].set(v)
        else:
            raise ValueError(f"unknown parameter {name!r}: expected one of {', '.join(PARAMETERS)}")
    sc = dataclasses.replace(sc, rod_moment_per_gauss=per_gauss, curves=curves,
                             residual_moment=moment, inertia=inertia)
    return dataclasses.replace(params, spacecraft=sc)
