"""The rod-model interface: any model of a rod's flux density B (G) as a function of the history
of the applied field H along it (Oe), under ``jit``, ``vmap`` and ``grad``.

A model is a pytree of its trainable parameters. Its state is a fixed-size pytree with at least
the fields ``b`` (G, at the last accepted step), ``depth`` (int32, entries of reversal memory in
use; 0 for a model without a stack), ``direction`` (+1 ascending, -1 descending) and the health
counters ``overflow_count`` and ``beyond_tip_count`` (int32). The functions below are the whole
interface; the simulator, :func:`hystjax.tracing.trace`, the sweeps, the long runs and the
calibration call only these:

* :func:`init`: the state at the initial field and its direction of change;
* :func:`update`: commit one accepted step to a new field;
* :func:`peek`: B at a new field without committing (an RK stage);
* :func:`update_rods`, :func:`peek_rods`, :func:`step_cache`: the same for rods stacked along a
  leading axis, with a per-step cache a model may share between the stage peeks and the commit;
* :func:`tip`: the field and flux density of the major loop's positive tip (for plots and range
  checks), :func:`major_loop`: the ascending major-loop branch, :func:`stretch`: the model with
  B and H scaled (the report's stretch factors, section 4.3.1).

Two kinds of model satisfy it:

* the GE 1964 tracer (:mod:`hystjax.hysteresis`), whose parameters are a
  :class:`~hystjax.curves.ReferenceCurves` table;
* subclasses of :class:`RodModel`, which implement the methods themselves
  (:class:`hystjax.preisach.Preisach`, :class:`hystjax.flatley_henretty.FlatleyHenretty`,
  :class:`hystjax.jiles_atherton.JilesAtherton`).
"""

from __future__ import annotations

import abc
from typing import ClassVar

import jax
import jax.numpy as jnp

from . import _pytree, hysteresis
from .curves import ReferenceCurves, polyval
from .hysteresis import DEFAULT_CAPACITY


class RodModel(abc.ABC):
    """Base of the rod models other than the GE table. A subclass is a pytree dataclass
    (:func:`hystjax._pytree.dataclass`) of its parameters and implements one rod's ``init``,
    ``update`` and ``peek``; the batched functions default to ``vmap`` of those."""

    #: The model's name in files and on the command line.
    name: ClassVar[str] = ""
    #: Its parameters in files: name -> the quantity it is ("B": G, "H": Oe, "1": a number).
    parameters: ClassVar[dict[str, str]] = {}
    #: Its static settings in files, with their defaults.
    settings: ClassVar[dict[str, int]] = {}
    #: The parameters that are arrays (tables of the quantity ``parameters`` names) in files.
    array_parameters: ClassVar[frozenset[str]] = frozenset()
    #: Whether it takes a demagnetising factor (a parameter ``d_m``, the file's
    #: ``demagnetizing_factor``): its other parameters are then the material's.
    demagnetizing: ClassVar[bool] = False

    @classmethod
    @abc.abstractmethod
    def create(cls, *args, source: str = "model", **kwargs):
        """Build the model from plain numbers (B in G, H in Oe) and settings, checking each;
        a bad value raises ValueError with a one-line message naming ``source`` and it."""

    @abc.abstractmethod
    def init(self, h0, initial_increment, *, capacity: int):
        """The state at field ``h0`` (Oe) approached in the direction of ``initial_increment``
        (Oe; only its sign counts, <= 0 descending)."""

    @abc.abstractmethod
    def update(self, state, h):
        """The state after an accepted step to field ``h`` (Oe)."""

    @abc.abstractmethod
    def peek(self, state, h):
        """B (G) at field ``h`` (Oe) reached from ``state``, without committing."""

    def step_cache(self, rods, *, branching: bool = True):
        """What a step of rods stacked along a leading axis computes once from the committed
        state for its stage peeks and its commit (None: nothing)."""
        del rods, branching

    def update_rods(self, rods, h, cache=None, *, branching: bool = True):
        """:meth:`update` for rods stacked along a leading axis, fields ``h`` (Oe)."""
        del cache, branching
        return jax.vmap(self.update)(rods, jnp.asarray(h, rods.b.dtype))

    def peek_rods(self, rods, h, cache=None, *, branching: bool = True):
        """:meth:`peek` for rods stacked along a leading axis; B (G) per rod."""
        del cache, branching
        return jax.vmap(self.peek)(rods, jnp.asarray(h, rods.b.dtype))

    @abc.abstractmethod
    def tip(self) -> tuple[jax.Array, jax.Array]:
        """(H, B) of the major loop's positive tip, Oe and G."""

    @abc.abstractmethod
    def major_loop(self, h):
        """B (G) on the ascending branch of the major loop at field ``h`` (Oe)."""

    @abc.abstractmethod
    def stretch(self, flux=None, field=None) -> RodModel:
        """The model with B multiplied by ``flux`` and H by ``field`` (None: 1)."""


@_pytree.dataclass
class StacklessState:
    """The state fields of a model without a reversal stack (Flatley-Henretty, Jiles-Atherton
    extend it with their own).

    Attributes:
        b: flux density at the last accepted step, G.
        h_prev: field at the last accepted step, Oe.
        direction: +1.0 if the field last rose, -1.0 if it last fell.
        depth: int32, always 0 (no reversal stack).
        overflow_count: int32, always 0.
        beyond_tip_count: int32, always 0 (the model is defined at every field).
    """

    b: jax.Array
    h_prev: jax.Array
    direction: jax.Array
    depth: jax.Array
    overflow_count: jax.Array
    beyond_tip_count: jax.Array

    @property
    def capacity(self) -> int:
        return 0


def step_direction(state, h):
    """(h, s): the new field ``h`` (Oe) in the state's dtype and the direction of the step to
    it from ``state.h_prev``: +1 rising, -1 falling, the previous direction when H is unchanged."""
    h = jnp.asarray(h, state.b.dtype)
    dh = h - state.h_prev
    s = jnp.where(dh > 0, 1.0, jnp.where(dh < 0, -1.0, state.direction)).astype(h.dtype)
    return h, s


#: What a spacecraft's ``rod_model`` may be.
Model = ReferenceCurves | RodModel


def _is_table(model) -> bool:
    return isinstance(model, ReferenceCurves)


def init(model, h0, initial_increment, *, capacity: int = DEFAULT_CAPACITY):
    """One rod's state at the initial field ``h0`` (Oe), reached in the direction of
    ``initial_increment`` (Oe; only its sign is used, <= 0 descending). ``capacity``: the
    reversal-stack entries of a model with memory (static)."""
    if _is_table(model):
        return hysteresis.init_rod(model, h0, initial_increment, capacity=capacity)
    return model.init(h0, initial_increment, capacity=capacity)


def update(model, state, h):
    """One rod's state after an accepted step to the field ``h`` (Oe); its ``b`` is B (G)."""
    if _is_table(model):
        return hysteresis.update_rod(model, state, h)
    return model.update(state, h)


def peek(model, state, h):
    """B (G) one rod would have at the field ``h`` (Oe) after an accepted step from ``state``,
    without committing anything (for the stages of an integrator)."""
    if _is_table(model):
        return hysteresis.peek_flux_density(model, state, h)
    return model.peek(state, h)


def step_cache(model, rods, *, branching: bool = True):
    """What a step of rods stacked along a leading axis can compute once from the committed
    state and share between its stage peeks and its commit (None when nothing): for the GE
    table, the two curves each rod can follow (:func:`hystjax.hysteresis.branches`), for the
    Preisach model its two branches (:meth:`hystjax.preisach.Preisach.branches`)."""
    if _is_table(model):
        return jax.vmap(hysteresis.branches, in_axes=(None, 0))(model, rods) if branching else None
    return model.step_cache(rods, branching=branching)


def update_rods(model, rods, h, cache=None, *, branching: bool = True):
    """:func:`update` for rods stacked along a leading axis, fields ``h`` (Oe) of that length.
    ``cache`` is :func:`step_cache`'s for this state (or None); ``branching`` as in
    :func:`hystjax.hysteresis.update_rods` (GE table only; other models ignore it)."""
    if _is_table(model):
        return hysteresis.update_rods(model, rods, h, cache, branching=branching)
    return model.update_rods(rods, h, cache, branching=branching)


def peek_rods(model, rods, h, cache=None, *, branching: bool = True):
    """:func:`peek` for rods stacked along a leading axis; returns B (G) per rod."""
    if _is_table(model):
        return hysteresis.peek_rods(model, rods, h, cache, branching=branching)
    return model.peek_rods(rods, h, cache, branching=branching)


def tip(model) -> tuple[jax.Array, jax.Array]:
    """(H, B) of the positive tip of the model's major loop, Oe and G."""
    if _is_table(model):
        return model.h_tip, model.b_tip
    return model.tip()


def major_loop(model, h):
    """B (G) on the ascending branch of the major loop at the field ``h`` (Oe); the descending
    branch is its mirror image, -major_loop(-h). For the GE table, reference curve 1 (section
    4.3.1), which starts at the negative tip."""
    if _is_table(model):
        return polyval(model.coefficients[0], jnp.asarray(h) + model.h_tip)
    return model.major_loop(h)


def stretch(model, flux=None, field=None):
    """The model with its flux density multiplied by ``flux`` and its field by ``field`` (the
    report's stretch factors, section 4.3.1; None leaves that axis alone). Traceable in both."""
    if not _is_table(model):
        return model.stretch(flux, field)
    coefficients, h_tip, b_tip = model.coefficients, model.h_tip, model.b_tip
    if flux is not None:
        coefficients, b_tip = coefficients * flux, b_tip * flux
    if field is not None:
        j = jnp.arange(coefficients.shape[1])
        coefficients, h_tip = coefficients / field**j, h_tip * field
    return ReferenceCurves(coefficients, h_tip, b_tip)


def name_of(model) -> str:
    """The model's name in files and on the command line ("ge1964" for a GE table)."""
    return "ge1964" if _is_table(model) else model.name
