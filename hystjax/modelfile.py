"""Rod-model files: ``hystjax-rod-model/1`` for the models of :mod:`hystjax.rodmodel`, and the
GE reference-curve table format (:mod:`hystjax.curves`), both read by :func:`read_model_file`
wherever a command takes a rod model.

The format ``hystjax-rod-model/1``::

    {"format": "hystjax-rod-model/1",
     "model": "flatley-henretty",
     "units": {"H": "Oe", "B": "G"},
     "parameters": {"b_s": 250.0, "b_r": 40.0, "h_c": 0.1508},
     "settings": {},
     "demagnetizing_factor": 0.0,
     "tip": {"H": 3.29, "B": 220.7},
     "provenance": "free text: where these numbers came from"}

Each parameter is in the file's unit of the quantity it is (the model's ``parameters`` table:
B or H); a table parameter (the Preisach model's ``everett``) is a list of rows in that unit.
``settings`` holds a model's static settings and is optional (the model's defaults;
Flatley-Henretty has none). ``demagnetizing_factor`` is optional (default 0). A model that
takes it has the material's parameters and feels the internal field: H - D J for
Jiles-Atherton (D the SI factor), H - D_M B for Preisach (the report's eq. 1, D_M in Oe/G; in a
soft rod the two numbers are the same). For Flatley-Henretty it must be 0: its parameters are
those of the rod as a whole (its apparent loop, in the applied field), as the GE tables are.
``tip`` is written for the reader's information (the model computes it) and ignored on
reading.
"""

from __future__ import annotations

import json
import math
import os
from typing import Any, NamedTuple

import numpy as np

from . import rodmodel, units
from .curves import FORMAT_TAG as CURVES_FORMAT_TAG
from .curves import CurvesFileError, curves_from_document
from .flatley_henretty import FlatleyHenretty
from .jiles_atherton import JilesAtherton
from .preisach import Preisach
from .textfiles import read_text_file, write_text_atomic

FORMAT_TAG = "hystjax-rod-model/1"

#: The models a ``hystjax-rod-model/1`` file may name.
MODELS: dict[str, type[rodmodel.RodModel]] = {
    m.name: m for m in (FlatleyHenretty, JilesAtherton, Preisach)}


class ModelFileError(CurvesFileError):
    """A rod-model file that cannot be used; the message is one line naming the file and the
    field at fault. A :class:`~hystjax.curves.CurvesFileError`, so code that handles bad
    tables handles bad model files too."""


class ModelFile(NamedTuple):
    """What a rod-model file holds: the model (Oe, G), the units the file was written in, and
    its provenance text."""

    model: rodmodel.Model
    h_unit: str
    b_unit: str
    provenance: str


def read_model_file(path: str | os.PathLike) -> ModelFile:
    """Read a rod model from a ``hystjax-rod-model/1`` or ``hystjax-reference-curves/1`` JSON
    file (told apart by its ``format``).

    Raises:
        ModelFileError or CurvesFileError: a one-line message naming the file and the field.
    """
    name = str(path)
    text = read_text_file(path, ModelFileError, bom=False)
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ModelFileError(f"{name}: not valid JSON (line {exc.lineno}, column {exc.colno}: "
                             f"{exc.msg})") from None
    return model_from_document(doc, source=name)


def model_from_document(doc: Any, *, source: str = "document") -> ModelFile:
    """Validate a parsed JSON document of either format and build its model in Oe and G."""
    if not isinstance(doc, dict):
        raise ModelFileError(f"{source}: expected a JSON object at the top level")
    fmt = doc.get("format")
    if fmt == CURVES_FORMAT_TAG:
        table = curves_from_document(doc, source=source)
        return ModelFile(table.curves, table.h_unit, table.b_unit, table.provenance)
    if fmt != FORMAT_TAG:
        raise ModelFileError(f"{source}: field 'format' is {fmt!r}, expected {FORMAT_TAG!r} or "
                             f"{CURVES_FORMAT_TAG!r}")
    kind = doc.get("model")
    if kind not in MODELS:
        raise ModelFileError(f"{source}: field 'model' is {kind!r}, expected one of "
                             + ", ".join(repr(k) for k in MODELS))
    cls = MODELS[kind]
    h_unit, b_unit = _units(doc, source)
    given = doc.get("parameters")
    if not isinstance(given, dict):
        raise ModelFileError(f"{source}: field 'parameters' must be an object with "
                             + ", ".join(cls.parameters))
    unknown = sorted(set(given) - set(cls.parameters))
    if unknown:
        raise ModelFileError(f"{source}: parameters.{unknown[0]} is not a parameter of {kind} "
                             f"(it has {', '.join(cls.parameters)})")
    values = {}
    for field, quantity in cls.parameters.items():
        if field not in given:
            raise ModelFileError(f"{source}: parameters.{field} is missing")
        v = given[field]
        if field in cls.array_parameters:
            values[field] = _convert(_table(v, f"{source}: parameters.{field}"), quantity, h_unit,
                                     b_unit, inward=True)
            continue
        if not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)):
            raise ModelFileError(f"{source}: parameters.{field} is {v!r}, expected a number")
        values[field] = _convert(v, quantity, h_unit, b_unit, inward=True)
    settings = dict(cls.settings)
    given_settings = doc.get("settings", {})
    if not isinstance(given_settings, dict):
        raise ModelFileError(f"{source}: field 'settings' must be an object")
    for field, v in given_settings.items():
        if field not in settings:
            raise ModelFileError(f"{source}: settings.{field} is not a setting of {kind} (it has "
                                 f"{', '.join(settings) or 'none'})")
        if not (isinstance(v, int) and not isinstance(v, bool)):
            raise ModelFileError(f"{source}: settings.{field} is {v!r}, expected an integer")
        settings[field] = v
    d_m = doc.get("demagnetizing_factor", 0.0)
    if cls.demagnetizing:
        values["d_m"] = d_m
    elif d_m != 0:
        raise ModelFileError(f"{source}: demagnetizing_factor is {d_m!r}; {kind} takes only 0 "
                             "(parameters of the rod as a whole, in the applied field)")
    provenance = doc.get("provenance", "")
    if not isinstance(provenance, str):
        raise ModelFileError(f"{source}: field 'provenance' must be a string")
    try:
        model = cls.create(**values, **settings, source=source)
    except ValueError as exc:
        raise ModelFileError(str(exc)) from None
    return ModelFile(model, h_unit, b_unit, provenance)


def model_to_document(model: rodmodel.RodModel, *, provenance: str, h_unit: str = "Oe",
                      b_unit: str = "G") -> dict:
    """The ``hystjax-rod-model/1`` document (a dict) for a model, written in the given units."""
    _check_units(h_unit, b_unit, "")
    h_tip, b_tip = (float(v) for v in rodmodel.tip(model))
    return {
        "format": FORMAT_TAG,
        "model": model.name,
        "units": {"H": h_unit, "B": b_unit},
        "parameters": {f: _convert(_plain(getattr(model, f)), q, h_unit, b_unit, inward=False)
                       for f, q in model.parameters.items()},
        "settings": {f: getattr(model, f) for f in model.settings},
        "demagnetizing_factor": float(model.d_m) if model.demagnetizing else 0.0,
        "tip": {"H": units.h_from_oe(h_tip, h_unit), "B": units.b_from_g(b_tip, b_unit)},
        "provenance": provenance,
    }


def save_model_file(path: str | os.PathLike, model: rodmodel.RodModel, *, provenance: str,
                    h_unit: str = "Oe", b_unit: str = "G") -> None:
    """Write a model as a ``hystjax-rod-model/1`` JSON file, atomically (a temporary file in
    the same folder, then a rename). For a GE table use :func:`hystjax.curves.save_curves`."""
    doc = model_to_document(model, provenance=provenance, h_unit=h_unit, b_unit=b_unit)
    write_text_atomic(path, json.dumps(doc, indent=1) + "\n")


def _units(doc, source) -> tuple[str, str]:
    unit_doc = doc.get("units")
    if not isinstance(unit_doc, dict):
        raise ModelFileError(f"{source}: field 'units' must be an object like "
                             '{"H": "Oe", "B": "G"}')
    h_unit, b_unit = unit_doc.get("H"), unit_doc.get("B")
    _check_units(h_unit, b_unit, f"{source}: field 'units': ")
    return h_unit, b_unit


#: quantity -> (to Oe or G, from Oe or G), each taking (value, unit).
_CONVERSIONS = {"H": (units.h_to_oe, units.h_from_oe), "B": (units.b_to_g, units.b_from_g)}


def _check_units(h_unit, b_unit, prefix: str) -> None:
    """ModelFileError, its message ``prefix`` and the unknown unit, unless both are known."""
    for quantity, unit in (("H", h_unit), ("B", b_unit)):
        try:
            _CONVERSIONS[quantity][0](1.0, unit)
        except ValueError as exc:
            raise ModelFileError(f"{prefix}{exc}") from None


def _convert(value, quantity: str, h_unit: str, b_unit: str, *, inward: bool):
    """A parameter (a number, or a table as nested lists) between the file's units and Oe and
    G (``inward``: to Oe and G). Every unit here is a factor, so a table converts entrywise."""
    if quantity not in _CONVERSIONS:
        return value
    to_internal, from_internal = _CONVERSIONS[quantity]
    unit = h_unit if quantity == "H" else b_unit
    convert = to_internal if inward else from_internal
    if isinstance(value, list):
        return (np.asarray(value, dtype=float) * convert(1.0, unit)).tolist()
    return convert(value, unit)


def _plain(value):
    """A model's parameter as plain JSON: a float, or a table as nested lists."""
    a = np.asarray(value)
    return float(a) if a.ndim == 0 else a.tolist()


def _table(value, where: str) -> list:
    """``value`` if it is a non-empty rectangular table (a list of equal-length lists) of finite
    numbers, else ModelFileError naming ``where``."""
    def number(x):
        return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)

    rows = value if isinstance(value, list) and value else None
    if rows is None or not all(isinstance(r, list) and r and len(r) == len(rows[0]) for r in rows):
        raise ModelFileError(f"{where} must be a table: a list of rows of equal length")
    for i, row in enumerate(rows):
        for j, x in enumerate(row):
            if not number(x):
                raise ModelFileError(f"{where}[{i}][{j}] is {x!r}, expected a number")
    return rows
