"""Centring factors and the fit of the strength relation from growth histories.

The scaling law behind the calibration (fracture convention): multiplying every tensile strength
by lambda multiplies every critical net pressure, and so every event volume and time, by lambda
while the break sequence stays the same. The K-vertex radius grows as t^(2/5), so the ratio
R_eq/R_K at every break level scales by lambda^(-2/5). Hence one run with factor a gives, without
re-running,

- at each level k the factor that would centre it: ``a (R_k/R_K(t_k))^(5/2)``;
- in a window of R/d the factor that centres the window's mean: ``a <R_k/R_K(t_k)>^(5/2)``.

For a strength that varies smoothly with d/r the same holds locally (the level's breaking cells
decide its time), which is how the relation is refined and verified.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from toughcal.growth.history import RADIUS_WINDOWS, GrowthHistory

__all__ = [
    "K_VERTEX_EXPONENT",
    "level_ratios",
    "level_centring_factors",
    "window_centring_factors",
    "RelationFit",
    "fit_relation",
]

#: d ln R / d ln t of the K vertex.
K_VERTEX_EXPONENT = 0.4


def level_ratios(history: GrowthHistory, reference_radius: Callable) -> dict[str, np.ndarray]:
    """Per break level: ``scaled_radius`` R_k/d (staircase midpoint), ``scaled_distance`` (mean
    distance of the breaking cells from the injection point / d) and ``ratio`` R_k/R_ref(t_k)."""
    levels = history.volume_levels()
    reference = np.asarray(reference_radius(levels["time"]), dtype=float)
    return {
        "scaled_radius": levels["radius"] / history.element_size,
        "scaled_distance": levels["distance"] / history.element_size,
        "ratio": levels["radius"] / reference,
        "ratio_before": levels["radius_before"] / reference,
        "ratio_after": levels["radius_after"] / reference,
    }


def level_centring_factors(ratio: np.ndarray, factor_used: np.ndarray | float) -> np.ndarray:
    """The factor that centres each level: a_used (R/R_ref)^(1/alpha), alpha = 2/5."""
    return np.asarray(factor_used, dtype=float) * np.asarray(ratio, dtype=float) ** (
        1.0 / K_VERTEX_EXPONENT
    )


def window_centring_factors(
    scaled_radius: np.ndarray,
    ratio: np.ndarray,
    factor_used: np.ndarray | float = 1.0,
    windows: Sequence[tuple[float, float]] = RADIUS_WINDOWS,
) -> list[float | None]:
    """The uniform factor that centres the mean radius of each window (None: window empty).

    For a uniform strength this is exact (the mean of ratio * lambda^(-2/5) is 1 for
    lambda = <ratio>^(5/2)); ``factor_used`` may be per level for a non-uniform strength, in which
    case the level-wise local approximation is used.
    """
    factors: list[float | None] = []
    scaled_radius = np.asarray(scaled_radius, dtype=float)
    used = np.broadcast_to(np.asarray(factor_used, dtype=float), scaled_radius.shape)
    for low, high in windows:
        inside = (scaled_radius >= low) & (scaled_radius < high)
        if not np.any(inside):
            factors.append(None)
            continue
        local = level_centring_factors(ratio[inside], used[inside])
        # exact for uniform strength: (<ratio>)^(5/2) * a
        weights = (local / used[inside]) ** K_VERTEX_EXPONENT
        factors.append(float(np.mean(used[inside]) * np.mean(weights) ** (1 / K_VERTEX_EXPONENT)))
    return factors


@dataclass(frozen=True)
class RelationFit:
    """Least-squares fit of a(x) = limit * (1 + slope x + curvature x^2), x = d/R.

    ``residuals`` are those of the fitted levels (a_level - a_fit)/a_fit; ``rms`` their root mean
    square; ``count`` the number of levels; ``x_range`` the fitted range of d/R.
    """

    limit: float
    slope: float
    curvature: float
    rms: float
    count: int
    x_range: tuple[float, float]
    residuals: np.ndarray

    def __call__(self, x) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        return self.limit * (1.0 + self.slope * x + self.curvature * x * x)


def fit_relation(
    scaled_radius: np.ndarray,
    level_factor: np.ndarray,
    minimum_scaled_radius: float = 8.0,
    quadratic: bool = False,
) -> RelationFit:
    """Fit the centring factor of the levels as a polynomial in x = d/R (R/d >= the minimum).

    The levels of a staircase scatter about their trend by the discreteness of the front; the fit
    averages over them with equal weights per level.
    """
    scaled_radius = np.asarray(scaled_radius, dtype=float)
    level_factor = np.asarray(level_factor, dtype=float)
    keep = scaled_radius >= minimum_scaled_radius
    x = 1.0 / scaled_radius[keep]
    y = level_factor[keep]
    columns = [np.ones_like(x), x] + ([x * x] if quadratic else [])
    design = np.stack(columns, axis=1)
    coefficients, *_ = np.linalg.lstsq(design, y, rcond=None)
    limit = float(coefficients[0])
    slope = float(coefficients[1] / limit)
    curvature = float(coefficients[2] / limit) if quadratic else 0.0
    fitted = design @ coefficients
    residuals = (y - fitted) / fitted
    return RelationFit(
        limit=limit,
        slope=slope,
        curvature=curvature,
        rms=float(np.sqrt(np.mean(residuals**2))),
        count=int(keep.sum()),
        x_range=(float(x.min()), float(x.max())),
        residuals=residuals,
    )
