"""Calibration parameters: the vocabulary's names and units, bounds by reparametrisation, and
SimParams.

The trainable parameters are a pytree (a dict of scalars) separate from the static settings;
their names are those of :mod:`hystjax.overrides` (:data:`PARAMETERS`), and its older spellings
(``residual_moment_x``, ``inertia_xx``) are read as the names they stand for. Each is bounded by
reparametrisation (:class:`Parameter`): the optimiser moves a free coordinate u and the
physical value is

    lower and upper bound:  value = lower + (upper - lower) sigmoid(u)
    lower bound only:       value = lower + exp(u)        (e.g. a positive scale: log)
    upper bound only:       value = upper - exp(u)
    no bound:               value = initial + scale u

:func:`apply_parameters` sets physical values on a :class:`hystjax.simulator.SimParams` through
:func:`hystjax.overrides.apply`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

import jax
import jax.numpy as jnp

from hystjax import overrides
from hystjax.simulator import SimParams

#: Name -> (unit, description) of every parameter :func:`calibrate` can fit: the vocabulary of
#: :data:`hystjax.overrides.NAMES`.
PARAMETERS = {name: (n.unit, n.description) for name, n in overrides.NAMES.items()}


@dataclasses.dataclass(frozen=True)
class Parameter:
    """One trainable parameter and its bounds (in the unit of :data:`PARAMETERS`).

    Attributes:
        name: a key of :data:`PARAMETERS` (an alias is stored as the name it stands for).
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
        object.__setattr__(self, "name", overrides.canonical(self.name))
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


def parameter(params: SimParams, name: str, *, initial: float | None = None, lower=None, upper=None,
              scale=None) -> Parameter:
    """A :class:`Parameter` with the defaults for ``name``: the starting value from ``params``
    (1 for the scale factors), and a lower bound of 0 for positive quantities (scale factors,
    diagonal inertia) unless bounds are given."""
    name = overrides.canonical(name)
    x0 = overrides.base_value(params, name) if initial is None else float(initial)
    if lower is None and upper is None and name in overrides.POSITIVE:
        lower = 0.0
    return Parameter(name, x0, lower, upper, scale)


def apply_parameters(params: SimParams, values: Mapping[str, jax.Array]) -> SimParams:
    """``params`` with the named values set (traceable; see :data:`PARAMETERS`): the scale
    factors multiply the base values, the moment and inertia elements replace them
    (:func:`hystjax.overrides.from_values`, :func:`hystjax.overrides.apply`)."""
    return overrides.apply(params, overrides.from_values(params, values))
