"""Per-element rock of a fracture plane: toughness, confining stress and leak-off per element.

:func:`rock_field` evaluates a :class:`~toughcal.materials.RockField` for a mesh, from (in this
order, each overriding the one before for the values it gives)

1. the case: ``[rock]`` toughness and confining stress, ``[fluid]`` leak-off, on every element;
2. the case's ``[[layers]]``: an element belongs to the band that holds its centroid's
   elevation (:func:`element_elevation`: the plane's y, or the global z for a mesh read in 3-D,
   i.e. with a :class:`~toughcal.mesh.core.PlaneTransform`);
3. a CSV (``--rock-field FILE.csv``): columns ``element_id,x,y`` checked against the mesh as the
   strength CSV is (:func:`toughcal.strength.files.read_element_columns`), and any of
   ``toughness``, ``confining_stress``, ``leak_off``;
4. Python: for each value a number, an array with one value per element, or a callable of the
   element positions (:func:`element_positions`: (n, 2) plane centroids, or (n, 3) global
   centroids for a mesh in 3-D) returning one value per element.

docs/layers.md describes the input format and how each growth model uses the fields.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from toughcal.materials import LAYER_VALUES, Case, RockField
from toughcal.strength.files import read_element_columns
from toughcal.validation import InputError

__all__ = [
    "ROCK_FIELD_COLUMNS",
    "element_elevation",
    "element_positions",
    "read_rock_field",
    "rock_field",
    "uniform_rock_field",
]

#: The value columns of a rock-field CSV (besides ``element_id,x,y``; ``area`` is checked if
#: present).
ROCK_FIELD_COLUMNS = tuple(LAYER_VALUES)
_ID_COLUMNS = ("element_id", "x", "y")


def element_positions(mesh) -> np.ndarray:
    """The element centroids: (n, 2) plane coordinates, or (n, 3) global coordinates for a mesh
    read in 3-D (with a plane transform)."""
    centroids = np.asarray(mesh.centroids, dtype=float)
    transform = getattr(mesh, "transform", None)
    if transform is None:
        return centroids
    return transform.to_global(centroids)


def element_elevation(mesh) -> np.ndarray:
    """The elevation of each element's centroid, the coordinate of the layers: the plane's y,
    or the global z for a mesh read in 3-D."""
    positions = element_positions(mesh)
    return positions[:, 2] if positions.shape[1] == 3 else positions[:, 1]


def read_rock_field(path: str | Path, mesh) -> dict[str, np.ndarray]:
    """The columns of a rock-field CSV for ``mesh`` (``element_id,x,y`` checked against it, as
    for strengths; at least one of ``toughness``, ``confining_stress``, ``leak_off``)."""
    columns = read_element_columns(
        path, mesh, parameter="rock_field", required=_ID_COLUMNS, optional=ROCK_FIELD_COLUMNS
    )
    values = {name: columns[name] for name in ROCK_FIELD_COLUMNS if name in columns}
    if not values:
        raise InputError(
            "rock_field",
            f"{path}: line 1",
            f"must have at least one of the columns {', '.join(ROCK_FIELD_COLUMNS)}",
            "besides element_id,x,y",
        )
    for name, array in values.items():
        bad = np.flatnonzero(array <= 0.0 if name == "toughness" else array < 0.0)
        if bad.size:
            bound = "> 0" if name == "toughness" else ">= 0"
            raise InputError(
                "rock_field",
                f"{path}: element {int(bad[0])}, {name}",
                f"must be {bound} {LAYER_VALUES[name]}",
                repr(float(array[bad[0]])),
            )
    return values


def _evaluate(name: str, value, mesh) -> np.ndarray:
    """A Python value of the rock on the mesh: a number, an (n_cells,) array or a callable of
    the element positions."""
    n = mesh.n_cells
    if callable(value):
        value = value(element_positions(mesh))
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(name, type(value).__name__, "must be numbers per element") from None
    if array.ndim == 0:
        return np.full(n, float(array))
    if array.shape != (n,):
        raise InputError(name, array.shape, f"must have one value per element ({n})")
    return array


def uniform_rock_field(mesh, case: Case) -> RockField:
    """The case's ``[rock]`` and ``[fluid]`` values on every element (no layers)."""
    n = mesh.n_cells
    return RockField(
        toughness=np.full(n, case.rock.toughness),
        confining_stress=np.full(n, case.rock.confining_stress),
        leak_off=np.full(n, case.fluid.leak_off),
        pore_pressure=case.rock.pore_pressure,
    )


def rock_field(
    mesh,
    case: Case,
    *,
    path: str | Path | None = None,
    toughness: float | np.ndarray | Callable | None = None,
    confining_stress: float | np.ndarray | Callable | None = None,
    leak_off: float | np.ndarray | Callable | None = None,
) -> RockField:
    """The per-element rock of ``case`` on ``mesh`` (module docstring: case, layers, the CSV at
    ``path``, then the Python values, each overriding the one before)."""
    base = uniform_rock_field(mesh, case)
    values = {name: getattr(base, name).copy() for name in LAYER_VALUES}
    if case.layers is not None:
        elevation = element_elevation(mesh)
        for name in LAYER_VALUES:
            if case.layers.sets(name):
                values[name] = case.layers.values(name, elevation, values[name][0])
    if path is not None:
        values.update(read_rock_field(path, mesh))
    given = {"toughness": toughness, "confining_stress": confining_stress, "leak_off": leak_off}
    for name, value in given.items():
        if value is not None:
            values[name] = _evaluate(name, value, mesh)
    return RockField(**values, pore_pressure=case.rock.pore_pressure)
