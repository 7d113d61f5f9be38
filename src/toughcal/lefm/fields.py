"""Fields in the fracture plane: toughness K_Ic(x, y, alpha) and confining stress sigma0(x, y).

A field is given as

- a number (uniform);
- an array of one value a cell (``(n_cells,)``, in mesh order): piecewise constant, a point takes
  the value of the grid cell that contains it (jumps sit on cell edges);
- a callable of arrays: ``f(x, y)`` or, for the toughness only, ``f(x, y, alpha)`` with alpha the
  direction of the outward front normal (radians, counter-clockwise from +x). Callables must
  broadcast and return values of the same shape.

:class:`LayeredField` (horizontal bands ``lower <= y < upper``, as the ``[[layers]]`` of a case
file) and :class:`EllipticalToughness` (the direction-dependent toughness under which an ellipse
grows self-similarly, docs/physics.md section 7) are ready-made callables.
:func:`toughness_function` and :func:`stress_function` turn any of these forms into one
vectorised function and check it.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from toughcal.mesh.core import Mesh
from toughcal.validation import InputError, check_finite, check_positive

__all__ = [
    "LayeredField",
    "Layer",
    "EllipticalToughness",
    "toughness_function",
    "stress_function",
]

ToughnessFunction = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]
StressFunction = Callable[[np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Layer:
    """A horizontal band ``lower <= y < upper`` (m) with its own value (use +-inf for open)."""

    lower: float
    upper: float
    value: float

    def __post_init__(self):
        lower, upper = float(self.lower), float(self.upper)
        if math.isnan(lower) or math.isnan(upper) or not lower < upper:
            raise InputError("layer", (self.lower, self.upper), "must have lower < upper (m)")
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)
        object.__setattr__(self, "value", check_finite("layer.value", self.value))


@dataclass(frozen=True)
class LayeredField:
    """``base`` everywhere except in the bands of ``layers`` (a later layer wins where bands
    overlap). Callable as ``f(x, y)``."""

    base: float
    layers: tuple[Layer, ...] = ()

    def __post_init__(self):
        object.__setattr__(self, "base", check_finite("base", self.base))
        layers = tuple(self.layers)
        for layer in layers:
            if not isinstance(layer, Layer):
                raise InputError("layers", type(layer).__name__, "must be Layer objects")
        object.__setattr__(self, "layers", layers)

    def __call__(self, x, y):
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        values = np.full(x.shape, self.base)
        for layer in self.layers:
            values = np.where((y >= layer.lower) & (y < layer.upper), layer.value, values)
        return values


@dataclass(frozen=True)
class EllipticalToughness:
    """``K_Ic(alpha) = toughness_x (cos^2 alpha + aspect^2 sin^2 alpha)^(-1/4)``.

    alpha is the direction of the front normal and ``aspect`` = b/a the ratio of the semi-axes
    (a along x). Under a uniform pressure the ellipse x^2/a^2 + y^2/b^2 = 1 then has K_I/K_Ic
    the same all along its front (Irwin's K_I(phi) with tan alpha = (a/b) tan phi), so it grows
    self-similarly; ``toughness_x`` is the toughness for growth along x (alpha = 0), and growth
    along y takes ``toughness_x / aspect^(1/2)``.
    """

    toughness_x: float
    aspect: float

    def __post_init__(self):
        object.__setattr__(
            self, "toughness_x", check_positive("toughness_x", self.toughness_x, "Pa m^1/2")
        )
        object.__setattr__(self, "aspect", check_positive("aspect", self.aspect))

    def __call__(self, x, y, alpha):
        alpha = np.asarray(alpha, dtype=float)
        factor = np.cos(alpha) ** 2 + self.aspect**2 * np.sin(alpha) ** 2
        return np.broadcast_to(self.toughness_x * factor**-0.25, np.broadcast(x, y, alpha).shape)


def _arity(function) -> int:
    try:
        parameters = inspect.signature(function).parameters.values()
    except (TypeError, ValueError):
        return 2
    positional = [
        p
        for p in parameters
        if p.kind in (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)
    ]
    if any(p.kind == inspect.Parameter.VAR_POSITIONAL for p in parameters):
        return 3
    return len(positional)


def _cell_lookup(values: np.ndarray, mesh: Mesh):
    grid = mesh.grid
    nx, ny = grid.shape
    table = values.reshape(grid.shape)
    x0, y0 = grid.origin
    d = grid.spacing

    def lookup(x, y):
        i = np.clip(np.rint((np.asarray(x) - x0) / d), 0, nx - 1).astype(np.int64)
        j = np.clip(np.rint((np.asarray(y) - y0) / d), 0, ny - 1).astype(np.int64)
        return table[i, j]

    return lookup


def _per_cell(parameter: str, field, mesh: Mesh) -> np.ndarray:
    values = np.asarray(field, dtype=np.float64)
    if values.shape != (mesh.n_cells,):
        raise InputError(
            parameter, values.shape, f"an array field must have one value a cell ({mesh.n_cells},)"
        )
    if not np.all(np.isfinite(values)):
        raise InputError(parameter, "non-finite entries", "must be finite numbers")
    return values


def _checked(parameter: str, function, positive: bool):
    def checked(*arguments):
        shape = np.broadcast(*arguments).shape
        try:
            values = np.asarray(function(*arguments), dtype=np.float64)
        except (TypeError, ValueError) as error:
            raise InputError(parameter, "callable", "must return numbers", str(error)) from None
        if values.shape != shape:
            values = np.broadcast_to(values, shape)
        if not np.all(np.isfinite(values)) or (positive and np.any(values <= 0.0)):
            bad = "> 0" if positive else "finite"
            raise InputError(parameter, "callable", f"must return {bad} values everywhere")
        return values

    return checked


def toughness_function(field, mesh: Mesh) -> ToughnessFunction:
    """K_Ic as one function ``(x, y, alpha) -> array`` (Pa m^1/2, checked > 0 at each call)."""
    if callable(field):
        if _arity(field) >= 3:
            return _checked("toughness", field, positive=True)
        planar = _checked("toughness", field, positive=True)
        return lambda x, y, alpha: planar(*np.broadcast_arrays(x, y, alpha)[:2])
    if np.ndim(field) == 0:
        value = check_positive("toughness", field, "Pa m^1/2")
        return lambda x, y, alpha: np.full(np.broadcast(x, y, alpha).shape, value)
    values = _per_cell("toughness", field, mesh)
    if np.any(values <= 0.0):
        raise InputError("toughness", "array", "must be > 0 in every cell (Pa m^1/2)")
    lookup = _cell_lookup(values, mesh)
    return lambda x, y, alpha: lookup(*np.broadcast_arrays(x, y, alpha)[:2])


def stress_function(field, mesh: Mesh) -> StressFunction:
    """sigma0 as one function ``(x, y) -> array`` (Pa, compression positive, finite)."""
    if callable(field):
        return _checked("confining_stress", field, positive=False)
    if np.ndim(field) == 0:
        value = check_finite("confining_stress", field)
        return lambda x, y: np.full(np.broadcast(x, y).shape, value)
    lookup = _cell_lookup(_per_cell("confining_stress", field, mesh), mesh)
    return lambda x, y: lookup(*np.broadcast_arrays(x, y))
