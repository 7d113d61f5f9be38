r"""Per-element geometric correction of the tensile strength (docs/correction.md).

The tensile-strength rule samples the effective stress ``sigma + p`` at the centroid of an intact
element next to the fracture. For a smooth front that stress is ``K_I/(2 pi s)^(1/2)``
(docs/physics.md section 3), but on a mesh the fracture is a set of whole elements, and the stress
at
the next centroid depends on where that centroid sits relative to the broken elements around it:
its own size and shape, its orientation against the front, and which of its neighbours are
already broken (a cell ending a flat facet of a square grid sees 15-20 % less stress than one in
a staircase corner for the same K_I). A uniform strength therefore gives an apparent toughness
that varies from element to element, and the fracture grows facets.

The correction assigns each element the stress factor it has when a round front centred on the
injection point reaches it:

    F_j = (sigma_j + p)/p   in the "digital disc" D_j = {cells k: r_k < r_j},

r being the distance of the centroid from the injection point: when the fracture is the centred
digital disc that element j is about to join, j reaches its strength exactly when the penny's
K_I reaches K_Ic if ``sigma_t,j`` is proportional to F_j. F_j is computed by a *local* elastic
problem: the cells of D_j within ``patch_radius`` (5.5 d) of j are loaded by a unit net pressure
(piecewise-constant displacement discontinuities, the model's own kernel), and F_j is the
effective stress this patch induces at j. Truncating the fracture to the patch changes F_j by a
smooth function of d/r_j alone (the same on every mesh family to about 1 %, measured against
the full digital-disc problem); dividing by the ring mean of the same computation on a square
grid, :data:`SQUARE_REFERENCE`, removes it. The geometric factor is

    g_j = F_j(patch) / F_square(d/r_j),

which is 1 on average over a ring of a square grid at every r, and carries the mesh family's
mean level elsewhere (over r = 10-28 d: +1.8 % on the perturbed grid, +2.9 % on triangles,
-0.9 % on Voronoi cells).

Everything is computed from the mesh and the injection point before any growth run, vectorised
(batched dense solves of about 50 unknowns per element) and deterministic: ties in r (symmetric
cells of a grid) are resolved with a relative tolerance, and the patch radius avoids lattice
distances, so that a mesh rotated together with its injection point gives the same factors.

The centring factor
-------------------
A uniformly pressurised (toughness-dominated) fracture has no preferred position: a circle of the
same radius anywhere has the same K_I. In the discrete model that neutral mode is unstable: the
growth selects the weakest candidates, and a fracture on a mesh without an exact symmetry walks
away from the injection point (by 5-15 d at R = 20 d with a uniform strength, and even with a
0.1 % random perturbation of a perfect grid). :func:`centring_factor` adds a weak, explicit
restoring term, a strength that grows slowly with r (``(r/r_ref)^beta``, beta = 0.04 beyond
10 d, 0.3 inside it), which costs a known, bounded radius bias of -(2/5) beta ln(R/r_ref)
(about +-1 % over R/d = 10-40). A fluid-driven fracture is anchored by its own flow and does not
need it. The calibration factor A(d/r) must be fitted *without* this term (on square grids,
whose symmetry keeps the fracture centred): a fit that includes it absorbs it and undoes it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from toughcal.elasticity import kernels
from toughcal.strength.relation import MODEL_FAMILIES, load_relation, mesh_family
from toughcal.validation import InputError, check_in_range, check_nonnegative, check_positive

__all__ = [
    "PATCH_RADIUS",
    "SQUARE_REFERENCE",
    "CentringSettings",
    "containing_cell",
    "distance_from_injection",
    "local_front_factor",
    "square_reference_factor",
    "geometric_factor",
    "centring_factor",
    "CORRECTED_FAMILY",
    "corrected_family",
    "corrected_strength_factor",
    "corrected_strength",
]

#: Radius (in element sizes d) of the patch of broken cells around each element. 5.5 avoids the
#: distances of square and hexagonal lattices, so no cell sits on the patch boundary of a grid.
PATCH_RADIUS = 5.5
#: Relative tolerance of "nearer the injection point": symmetric cells of a grid tie.
ORDER_TOLERANCE = 1e-9

#: Ring mean of the patch factor on a square grid, F_square(x) = c0 + c1 x + c2 x^2 with
#: x = d/r, fitted over r = 4-60 d (``benchmarks/bench_correction.py --reference``; residual
#: of the ring means below 0.3 %). Filled in by the measurement recorded in docs/correction.md.
SQUARE_REFERENCE = (2.4173, -1.6212, -0.0845)


@dataclass(frozen=True)
class CentringSettings:
    """The restoring term c(r) of :func:`centring_factor` (see the module docstring).

    gradient beta (d ln sigma_t / d ln r) beyond ``core_radius``; core_gradient inside it;
    reference_radius where c = 1; radii in element sizes d.
    """

    gradient: float = 0.04
    core_gradient: float = 0.3
    core_radius: float = 10.0
    reference_radius: float = 20.0

    def __post_init__(self) -> None:
        check_in_range("centring gradient", self.gradient, 0.0, 0.5)
        check_in_range("centring core_gradient", self.core_gradient, 0.0, 2.0)
        check_positive("centring core_radius", self.core_radius, "element sizes")
        check_positive("centring reference_radius", self.reference_radius, "element sizes")


def _injection_point(injection_point) -> np.ndarray:
    try:
        point = np.asarray(injection_point, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        point = np.zeros(0)
    if point.shape != (2,) or not np.all(np.isfinite(point)):
        raise InputError("injection_point", injection_point, "must be two finite numbers X,Y (m)")
    return point


def containing_cell(mesh, injection_point) -> int:
    """Index of the cell that contains the injection point; InputError if none does.

    A point on an edge or a corner belongs to the lowest-numbered cell touching it (tolerance
    1e-9 of the cell's size).
    """
    point = _injection_point(injection_point)
    tree = cKDTree(mesh.centroids)
    count = min(mesh.n_cells, 16)
    _, nearest = tree.query(point, k=count)
    for cell in np.sort(np.atleast_1d(nearest)):
        polygon = mesh.cell_polygon(int(cell))
        edge = np.roll(polygon, -1, axis=0) - polygon
        relative = point - polygon
        cross = edge[:, 0] * relative[:, 1] - edge[:, 1] * relative[:, 0]
        scale = np.linalg.norm(edge, axis=1) * math.sqrt(mesh.areas[cell])
        if np.all(cross >= -1e-9 * scale):
            return int(cell)
    lower = mesh.vertices.min(axis=0)
    upper = mesh.vertices.max(axis=0)
    raise InputError(
        "injection_point",
        tuple(float(v) for v in point),
        "must lie inside the mesh (in one of its cells)",
        f"mesh extent x [{lower[0]:.6g}, {upper[0]:.6g}], y [{lower[1]:.6g}, {upper[1]:.6g}] m "
        "in the plane's local coordinates",
    )


def distance_from_injection(mesh, injection_point) -> np.ndarray:
    """r_j = |centroid_j - injection point| (m), shape (n_cells,)."""
    offsets = mesh.centroids - _injection_point(injection_point)
    return np.hypot(offsets[:, 0], offsets[:, 1])


def _patch_pairs(mesh, distance: np.ndarray, patch_radius: float):
    """(target j, source k) pairs with |c_k - c_j| < patch_radius d and r_k < r_j, sorted."""
    d = mesh.element_size
    tree = cKDTree(mesh.centroids)
    pairs = tree.query_pairs(patch_radius * d, output_type="ndarray")
    if len(pairs) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    both = np.concatenate([pairs, pairs[:, ::-1]])
    target, source = both[:, 0], both[:, 1]
    nearer = distance[source] < distance[target] - ORDER_TOLERANCE * np.maximum(distance[target], d)
    target, source = target[nearer], source[nearer]
    order = np.lexsort((source, target))
    return target[order], source[order]


def local_front_factor(
    mesh,
    injection_point=(0.0, 0.0),
    *,
    patch_radius: float = PATCH_RADIUS,
    chunk_entries: int = 4_000_000,
) -> np.ndarray:
    """F_j: effective stress (sigma + p)/p at centroid j of the local digital disc (module doc).

    For each cell j the cells k with r_k < r_j within ``patch_radius`` element sizes of j carry
    a unit net pressure; their openings solve the collocation equations restricted to the patch,
    and F_j = 1 + sigma_j (tension-positive; the element ahead carries the fracture pressure).
    Cells with no nearer cell in their patch (the injection cell) get NaN.

    Returns (n_cells,) float64. Cost: about n_cells (pi patch_radius^2 / 2)^2 kernel entries and
    as many batched solves of that size; elements are processed in chunks of about
    ``chunk_entries`` matrix entries.
    """
    patch_radius = check_positive("patch_radius", patch_radius, "element sizes")
    distance = distance_from_injection(mesh, injection_point)
    target, source = _patch_pairs(mesh, distance, patch_radius)
    n_cells = mesh.n_cells
    counts = np.bincount(target, minlength=n_cells)
    starts = np.zeros(n_cells + 1, dtype=np.int64)
    np.cumsum(counts, out=starts[1:])
    result = np.full(n_cells, np.nan)
    edge_starts, edge_ends, edge_mask = mesh.edges()
    targets = np.asarray(mesh.centroids, dtype=np.float64)
    # Cells in order of patch size, so that a chunk pads little.
    cells = np.flatnonzero(counts > 0)
    cells = cells[np.argsort(counts[cells], kind="stable")]
    begin = 0
    while begin < cells.size:
        count = max(1, chunk_entries // int(counts[cells[begin]]) ** 2)
        size = int(counts[cells[min(begin + count, cells.size) - 1]])
        count = max(1, min(count, chunk_entries // size**2))
        chunk = cells[begin : begin + count]
        size = int(counts[chunk].max())
        result[chunk] = _chunk_factor(
            chunk, counts, starts, source, size, targets, edge_starts, edge_ends, edge_mask
        )
        begin += chunk.size
    return result


def _chunk_factor(chunk, counts, starts, source, size, targets, edge_starts, edge_ends, mask):
    m = chunk.size
    slot = np.arange(size)
    valid = slot[None, :] < counts[chunk][:, None]
    index = np.where(valid, starts[chunk][:, None] + slot[None, :], 0)
    patch = np.where(valid, source[index], -1)  # (m, size) source cells, -1 padding
    both = valid[:, :, None] & valid[:, None, :]
    rows = np.broadcast_to(patch[:, :, None], (m, size, size))[both]
    cols = np.broadcast_to(patch[:, None, :], (m, size, size))[both]
    matrix = np.zeros((m, size, size))
    matrix[both] = kernels.cell_factor_pairs(targets, edge_starts, edge_ends, mask, rows, cols)
    # Padding: identity rows and columns with a zero right-hand side.
    pad = ~valid
    diagonal = np.arange(size)
    matrix[:, diagonal, diagonal] += pad
    rhs = valid.astype(float)
    openings = np.linalg.solve(matrix, rhs[:, :, None])[:, :, 0]
    row_targets = np.broadcast_to(chunk[:, None], (m, size))[valid]
    coupling = np.zeros((m, size))
    coupling[valid] = kernels.cell_factor_pairs(
        targets, edge_starts, edge_ends, mask, row_targets, patch[valid]
    )
    # G w' = 1 on the patch (w' = E'/(8 pi) w); the traction at j is G_jB w', the tensile stress
    # its negative, and the effective stress adds the unit fluid pressure.
    return 1.0 - np.sum(coupling * openings, axis=1)


def square_reference_factor(relative_size) -> np.ndarray:
    """F_square(x), x = d/r: ring mean of :func:`local_front_factor` on a square grid."""
    x = np.asarray(relative_size, dtype=float)
    c0, c1, c2 = SQUARE_REFERENCE
    return c0 + c1 * x + c2 * x * x


def geometric_factor(
    mesh,
    injection_point=(0.0, 0.0),
    *,
    centring: bool | CentringSettings = True,
    patch_radius: float = PATCH_RADIUS,
) -> np.ndarray:
    """The per-element factor g_j of the corrected strength sigma_t = A(d/r) g K_Ic/sqrt(d).

    ``g_j = F_j / F_square(d/r_j)`` (module docstring), times the centring factor c(r) unless
    ``centring=False`` (pass :class:`CentringSettings` to change it). An element without a
    nearer cell in its patch (the one at the injection point) gets the reference value 1.
    Finite and positive for every valid mesh.
    """
    d = mesh.element_size
    distance = distance_from_injection(mesh, injection_point)
    factor = local_front_factor(mesh, injection_point, patch_radius=patch_radius)
    reference = square_reference_factor(d / np.maximum(distance, d))
    g = factor / reference
    g = np.where(np.isfinite(g), g, 1.0)
    if not np.all(g > 0.0):
        bad = int(np.flatnonzero(~(g > 0.0))[0])
        raise InputError(
            "mesh",
            f"cell {bad}",
            "gives a non-positive geometric factor: the local elastic problem is degenerate",
            f"g = {g[bad]!r}",
        )
    if centring is False:
        return g
    settings = centring if isinstance(centring, CentringSettings) else CentringSettings()
    return g * centring_factor(mesh, injection_point, settings)


def centring_factor(
    mesh, injection_point=(0.0, 0.0), settings: CentringSettings | None = None
) -> np.ndarray:
    """c(r) = (r_c/r_ref)^beta (r/r_c)^beta_core inside r_c, (r/r_ref)^beta beyond (r >= d)."""
    settings = settings or CentringSettings()
    d = mesh.element_size
    scaled = np.maximum(distance_from_injection(mesh, injection_point) / d, 1.0)
    check_nonnegative("centring gradient", settings.gradient)
    core = settings.core_radius
    outer = np.power(np.maximum(scaled, core) / settings.reference_radius, settings.gradient)
    inner = np.power(np.minimum(scaled, core) / core, settings.core_gradient)
    return outer * inner


#: Name of the relation family of the corrected model: A(d/r) fitted by ``toughcal calibrate`` on
#: square grids with the geometric factor and no centring term, used for every mesh family (the
#: geometric factor carries what differs between them).
CORRECTED_FAMILY = "corrected"


def corrected_family(family: str) -> str:
    """The corrected model's relation family for a relation family: :data:`CORRECTED_FAMILY`
    for the displacement-discontinuity model's mesh families (one A for all of them), and
    ``<family>-corrected`` for another elasticity model's family (``blocks-corrected``: the
    block model samples the stress ahead differently, so its level differs)."""

    return f"{family}-corrected" if family in MODEL_FAMILIES.values() else CORRECTED_FAMILY


def corrected_strength_factor(relation, family: str, element_size: float, distance):
    """A(d/r) of the corrected model: the relation's :func:`corrected_family` of ``family``.
    A relation without it is refused (InputError): there is no fallback level, and the DDM's
    must not stand in for another model's (on the block model it is 21 % too low)."""
    if relation is None:
        relation = load_relation()
    name = corrected_family(family)
    if name not in relation.families:
        raise InputError(
            "relation",
            name,
            "is needed for the corrected strength (the A(d/r) of the corrected model): "
            "calibrate it with toughcal calibrate"
            + (f" --models {family}" if name != CORRECTED_FAMILY else ""),
        )
    return relation.strength_factor(name, element_size, distance)


def corrected_strength(
    mesh,
    rock,
    injection_point=(0.0, 0.0),
    ahead_pressure: str = "fracture",
    relation=None,
    *,
    centring: bool | CentringSettings = True,
    family: str | None = None,
) -> np.ndarray:
    """sigma_t,j = A(d/r_j) g_j K_Ic/sqrt(d) (Pa), the corrected strength of every element.

    ``family`` is the relation family (default the mesh family; ``"blocks"`` for the
    block-and-joint model, whose A(d/r) is the relation's ``blocks-corrected`` entry).

    In the pore convention the pressure the element ahead misses is subtracted as in the
    calibrated relation, ``- (sigma0 - p_pore) - p_c(r_j)`` (docs/calibration.md); the values
    may then be negative, which is the honest strength of that convention.
    """

    toughness = check_positive("toughness", rock.toughness, "Pa m^1/2")
    containing_cell(mesh, injection_point)
    d = mesh.element_size
    distance = distance_from_injection(mesh, injection_point)
    family = family or mesh_family(mesh)
    if relation is None:
        relation = load_relation()
    factor = corrected_strength_factor(relation, family, d, distance)
    strength = factor * geometric_factor(mesh, injection_point, centring=centring)
    strength = strength * toughness / math.sqrt(d)
    if ahead_pressure == "fracture":
        return strength
    if ahead_pressure != "pore":
        raise InputError("ahead_pressure", ahead_pressure, "must be 'fracture' or 'pore'")
    check_nonnegative("confining_stress", rock.confining_stress, "Pa")
    check_nonnegative("pore_pressure", rock.pore_pressure, "Pa")
    return (
        strength
        - (rock.confining_stress - rock.pore_pressure)
        - relation.breaking_net_pressure(corrected_family(family), toughness, d, distance)
    )
