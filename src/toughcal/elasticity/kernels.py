r"""Pure array kernels: the normal traction needed to hold a uniform opening over a planar region.

Physics and conventions
-----------------------
A displacement discontinuity (opening) ``w(x')`` over a region Omega of the plane z = 0 of an
infinite isotropic elastic medium (plane-strain modulus E' = E / (1 - nu^2)) induces in that plane
the normal stress

    sigma_zz(x) = (E' / (8 pi)) f.p. Int_Omega w(x') / |x - x'|^3 dA'

(tension-positive; "f.p." is Hadamard's finite part when x lies in Omega). The kernels here return
the *traction needed to hold the opening*, compression-positive,

    t(x) = -sigma_zz(x) = (E' w / (8 pi)) G(x; Omega)   for a uniform opening w over Omega,

    G(x; Omega) = - f.p. Int_Omega dA' / |x - x'|^3          (units 1/m).

So t > 0 (a pressure) holds a cell open, and the tensile stress an opening induces at an intact
point outside is sigma_zz = -t > 0 (there G < 0).

Edge-sum form (derivation)
--------------------------
In two dimensions, with rho = x' - x and rho = |rho|, div'(rho / rho^3) = rho^-1 d/drho (rho rho^-2)
= -rho^-3. Hence by the divergence theorem, for x outside Omega,

    G(x; Omega) = Int_Omega div'(rho / rho^3) dA' = sum over edges  Int_edge (rho . n) / rho^3 ds,

n being the outward normal. For x inside Omega, remove a disc B_eps around x: the integral over
Omega \ B_eps gains the inner circle, on which (rho . n) / rho^3 = -1 / eps^2 over a length
2 pi eps, i.e. -(-2 pi / eps); the finite part drops exactly this divergent 2 pi / eps, so the
same edge sum is the finite part. On an edge, rho . n = h (constant: h = (x_edge - x) . n, the
signed distance of the edge's line from x) and rho^2 = h^2 + s^2, with s the tangential coordinate
measured from the foot of the perpendicular from x (tangent from the edge's start to its end), so

    Int_{s1}^{s2} h ds / (h^2 + s^2)^(3/2) = (1/h) (s2 / r2 - s1 / r1),   r = sqrt(h^2 + s^2).

Checks: the disc of radius R at its centre gives 2 pi / R (a uniform opening w needs the traction
t = E' w / (4 R) there); the square of side d at its centre gives
4 (2/d) (2 (d/2) / (d / sqrt 2)) = 8 sqrt(2) / d, so C_self = sqrt(2) E' / (pi d).

For an axis-aligned rectangle [x1, x2] x [y1, y2] the four edge terms regroup by corner into
G = F(a2, b2) - F(a1, b2) - F(a2, b1) + F(a1, b1), F(a, b) = sqrt(a^2 + b^2) / (a b),
a_i = x_i - x, b_j = y_j - y (:func:`rectangle_factor_by_corners`). The corner form cancels
O(1/rho) terms to an O(d^2/rho^3) result (losing (rho/d)^2 in relative precision far away); the
edge form cancels O(d/rho^2) terms (losing only rho/d), so the operators use the edge form.

Numerical stability: when x lies near the extension of an edge (h -> 0 with s1, s2 of the same
sign) the two terms s2/r2 and s1/r1 both tend to +-1 and their difference divided by h cancels.
There the algebraically equal form

    (1/h) (s2/r2 - s1/r1) = h (s2^2 - s1^2) / (r1 r2 (s2 r1 + s1 r2))

has no cancellation (s2 r1 and s1 r2 have the same sign); it is used whenever s1 s2 > 0. When the
foot lies within the edge (s1 s2 <= 0) the direct form is stable; it is singular only for x on the
edge itself (h = 0), where the traction of a uniform opening is indeed infinite.

Shapes: targets (..., 2); polygons are (corners, 2) counter-clockwise, or batches of edges given
as start and end points. All functions are pure and vectorised over leading dimensions.
"""

from __future__ import annotations

import math

import numpy as np

from toughcal.elasticity import _compiled

__all__ = [
    "traction_prefactor",
    "edge_factor",
    "polygon_factor",
    "rectangle_factor",
    "rectangle_factor_by_corners",
    "cell_factor_matrix",
    "cell_factor_pairs",
]


def traction_prefactor(plane_strain_modulus: float) -> float:
    """E' / (8 pi): traction (Pa) = prefactor * opening (m) * G (1/m)."""
    return plane_strain_modulus / (8.0 * math.pi)


def edge_factor(targets, starts, ends) -> np.ndarray:
    """Edge terms (1/h) (s2/r2 - s1/r1) of G for straight edges, broadcast over leading axes.

    Parameters
    ----------
    targets : (..., 2) points x (m).
    starts, ends : (..., 2) edge end points (m), broadcastable against ``targets``; the edge's
        outward normal is its tangent turned clockwise, i.e. the edge belongs to a
        counter-clockwise polygon. Zero-length edges (start == end) contribute 0.

    Returns
    -------
    (...) the contribution of each edge to G(x; Omega) (1/m).
    """
    targets = np.asarray(targets, dtype=np.float64)
    starts = np.asarray(starts, dtype=np.float64)
    ends = np.asarray(ends, dtype=np.float64)
    edge = ends - starts
    length = np.hypot(edge[..., 0], edge[..., 1])
    safe_length = np.where(length > 0.0, length, 1.0)
    tangent_x = edge[..., 0] / safe_length
    tangent_y = edge[..., 1] / safe_length
    rel_x = starts[..., 0] - targets[..., 0]
    rel_y = starts[..., 1] - targets[..., 1]
    # Outward normal of a counter-clockwise polygon: (t_y, -t_x).
    h = rel_x * tangent_y - rel_y * tangent_x
    s1 = rel_x * tangent_x + rel_y * tangent_y
    s2 = s1 + length
    r1 = np.sqrt(h * h + s1 * s1)
    r2 = np.sqrt(h * h + s2 * s2)
    same_side = s1 * s2 > 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        direct = (s2 / r2 - s1 / r1) / h
        stable = h * (s2 * s2 - s1 * s1) / (r1 * r2 * (s2 * r1 + s1 * r2))
    value = np.where(same_side, stable, direct)
    return np.where(length > 0.0, value, 0.0)


def polygon_factor(targets, polygon) -> np.ndarray:
    """G(x; polygon) for one polygon, at targets (..., 2) -> (...).

    ``polygon`` (corners, 2), counter-clockwise (a clockwise polygon gives -G). The result is the
    finite part for targets inside, the ordinary integral outside; infinite on the boundary.
    """
    polygon = np.asarray(polygon, dtype=np.float64)
    targets = np.asarray(targets, dtype=np.float64)
    starts = polygon
    ends = np.roll(polygon, -1, axis=0)
    terms = edge_factor(targets[..., None, :], starts, ends)
    return terms.sum(axis=-1)


def rectangle_factor(targets, lower, upper) -> np.ndarray:
    """G(x; [x1, x2] x [y1, y2]) by the edge sum (stable form), broadcast -> (...).

    ``lower`` = (x1, y1), ``upper`` = (x2, y2), both (..., 2) broadcastable against targets.
    """
    targets = np.asarray(targets, dtype=np.float64)
    lower = np.asarray(lower, dtype=np.float64)
    upper = np.asarray(upper, dtype=np.float64)
    x1, y1 = lower[..., 0], lower[..., 1]
    x2, y2 = upper[..., 0], upper[..., 1]
    corners = [
        np.stack(np.broadcast_arrays(x1, y1), axis=-1),
        np.stack(np.broadcast_arrays(x2, y1), axis=-1),
        np.stack(np.broadcast_arrays(x2, y2), axis=-1),
        np.stack(np.broadcast_arrays(x1, y2), axis=-1),
    ]
    total = 0.0
    for k in range(4):
        total = total + edge_factor(targets, corners[k], corners[(k + 1) % 4])
    return np.asarray(total)


def rectangle_factor_by_corners(a1, a2, b1, b2) -> np.ndarray:
    """G of a rectangle by the corner form F(a2,b2) - F(a1,b2) - F(a2,b1) + F(a1,b1).

    a_i = x_i - x, b_j = y_j - y (m), broadcast; F(a, b) = sqrt(a^2 + b^2) / (a b). Exact, but it
    loses (distance / size)^2 in relative precision far from the rectangle (module docstring);
    kept as the textbook form for checks.
    """
    a1, a2, b1, b2 = (np.asarray(v, dtype=np.float64) for v in (a1, a2, b1, b2))

    def corner(a, b):
        return np.sqrt(a * a + b * b) / (a * b)

    return corner(a2, b2) - corner(a1, b2) - corner(a2, b1) + corner(a1, b1)


def cell_factor_matrix(
    targets,
    edge_starts,
    edge_ends,
    edge_mask,
    *,
    compiled: bool | None = None,
    chunk_entries: int = 4_000_000,
):
    """Dense G[i, j] = G(targets[i]; cell j) for cells given as padded edge arrays.

    Parameters
    ----------
    targets : (m, 2) collocation points (m).
    edge_starts, edge_ends : (n, max_corners, 2) edges of n counter-clockwise cells.
    edge_mask : (n, max_corners) bool, False for padding edges (which must come last).
    compiled : use the numba kernel (default: when numba imports; about 12 times faster than
        numpy, see benchmarks/results/elasticity.md); False forces the numpy edge sum.
    chunk_entries : numpy path only: rows in chunks of about this many (target, edge) pairs.

    Returns
    -------
    (m, n) float64 matrix of G (1/m).
    """
    targets = np.asarray(targets, dtype=np.float64).reshape(-1, 2)
    edge_mask = np.asarray(edge_mask, dtype=bool)
    if (_compiled.available() if compiled is None else compiled) and targets.size:
        return _compiled.factor_matrix(targets, edge_starts, edge_ends, edge_mask.sum(axis=1))
    n_cells, max_corners = edge_mask.shape
    result = np.empty((len(targets), n_cells))
    rows_per_chunk = max(1, chunk_entries // max(1, n_cells * max_corners))
    # Padding edges contribute nothing: make them zero-length.
    ends = np.where(edge_mask[..., None], edge_ends, edge_starts)
    for begin in range(0, len(targets), rows_per_chunk):
        block = targets[begin : begin + rows_per_chunk, None, None, :]
        terms = edge_factor(block, edge_starts[None], ends[None])
        result[begin : begin + rows_per_chunk] = terms.sum(axis=-1)
    return result


def cell_factor_pairs(
    targets,
    edge_starts,
    edge_ends,
    edge_mask,
    rows,
    cols,
    *,
    compiled: bool | None = None,
    chunk_pairs: int = 1_000_000,
) -> np.ndarray:
    """G(targets[rows[p]]; cell cols[p]) for a list of (row, col) pairs -> (n_pairs,)."""
    rows = np.asarray(rows, dtype=np.int64)
    cols = np.asarray(cols, dtype=np.int64)
    edge_mask = np.asarray(edge_mask, dtype=bool)
    if (_compiled.available() if compiled is None else compiled) and rows.size:
        return _compiled.factor_pairs(
            targets, edge_starts, edge_ends, edge_mask.sum(axis=1), rows, cols
        )
    ends = np.where(edge_mask[..., None], edge_ends, edge_starts)
    result = np.empty(rows.size)
    for begin in range(0, rows.size, chunk_pairs):
        r = rows[begin : begin + chunk_pairs]
        c = cols[begin : begin + chunk_pairs]
        terms = edge_factor(targets[r, None, :], edge_starts[c], ends[c])
        result[begin : begin + chunk_pairs] = terms.sum(axis=-1)
    return result
