"""Block-and-joint elasticity: two elastic blocks joined across the fracture plane by contacts.

The second elasticity back end of the growth driver, built the way a distinct element code
(3DEC) sees a fracture: a joint between two blocks meshed with tetrahedra, with a contact at
every joint-face node. Mode I symmetry about the joint (z = 0) leaves one block, ``z >= 0``,
with the joint as a symmetry plane:

- elasticity: linear (P1, constant-strain) tetrahedra assembled by scikit-fem, the zones of a
  distinct element code's deformable blocks; far faces (x, y = +-block_size/2, z = block_size/2)
  fixed; on the joint the in-plane displacement is free (no shear across a mode I symmetry plane);
- contacts: at each joint node i, contact area a_i (the fracture-plane cell of the node) and
  normal stiffness k_n (Pa/m). The joint opening is w_i = 2 u_z,i (the other block moves by
  -u_z); an intact contact carries the normal stress sigma_i = k_n w_i (tension positive), i.e.
  a spring 2 k_n a_i on the block's u_z; a broken contact carries the fluid pressure, a force
  p a_i, and no spring.

Fracture-plane cells are the joint nodes' tributary squares: the nodes of the fine region of the
block mesh sit at the cell centres of a square-grid :class:`~toughcal.mesh.Mesh`, so the growth
driver's cells, neighbours, strength rules and front measures are those of a real mesh. The
contact area is the cell area d^2, which is also the P1 tributary area (one third of the adjacent
joint-face triangles: the rule of 3DEC's sub-contacts) at every node except the centre (4/3 d^2,
where the symmetric triangulation's diagonals meet; see :mod:`.blockmesh`); keeping the cell area
there keeps the block's fluid volume equal to the driver's sum of cell area times opening.

Solution. The block's stiffness with every contact intact is factorised once (SuperLU, geometric
nested-dissection ordering, no pivoting: the matrix is symmetric positive definite) with the
joint's normal dofs J ordered last; the trailing block of that factorisation is the joint's
condensed stiffness ``S = K_JJ - K_JR K_RR^-1 K_RJ`` (n_J x n_J, N/m), exactly what the contacts
see. With D = diag(2 k_n a) and the intact-joint flexibility ``H = (S + D)^-1``, breaking the
contacts B removes D_B: a rank-|B| change, solved in the Woodbury (capacitance) form

    C = D_B^-1 - H_BB  (symmetric positive definite),  C F = D_B^-1 a_B p,
    u = H[:, B] F,     u_B = D_B^-1 (F - a_B p),

where F is the total force on the intact-joint block at B (pressure plus the released spring
forces). C grows by bordering as B grows, in :class:`~.incremental.IncrementalLU`; its entries are
read from ``D^-1 S H`` (an identity for D^-1 - H that avoids subtracting two nearly equal
flexibilities when the contacts are stiff). Each event costs O(n_J k) to border k new contacts and
two triangular sweeps.

Problems symmetric about x = 0 and y = 0 through the joint centre (a square grid grown from its
central cell with a symmetric strength field) can be solved on the quadrant block (``symmetry=
"quarter"``): four times fewer unknowns, about ten times less factorisation time. The quadrant's
nodes on the symmetry planes carry half (the centre a quarter) of their contact area, and the
response refuses a broken set that is not symmetric.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from functools import lru_cache
from typing import Any

import numpy as np
import scipy.linalg
import scipy.sparse as sparse
import scipy.sparse.linalg as sparse_linalg

from toughcal.elasticity.blockmesh import (
    BODY_DIAGONALS,
    block_tet_mesh,
    graded_coordinates,
    nested_dissection_order,
    node_grid_indices,
)
from toughcal.validation import (
    InputError,
    SolverError,
    check_in_range,
    check_poisson_ratio,
    check_positive,
)

__all__ = [
    "SYMMETRIES",
    "TETRAHEDRA",
    "DEFAULT_JOINT_STIFFNESS_RATIO",
    "DEFAULT_BLOCK_SIZE_RATIO",
    "DEFAULT_GROWTH_RATIO",
    "DEFAULT_JOINT_GROWTH_RATIO",
    "BlockSettings",
    "BlockJoint",
    "PennyOpenings",
    "build_block_joint",
    "cached_block_joint",
    "assemble_elastic_stiffness",
    "condensed_joint_stiffness",
    "pressurised_penny_openings",
]

#: ``"quarter"``: solve on the quadrant x, y >= 0 (symmetric problems); ``"none"``: full block.
SYMMETRIES = ("quarter", "none")
#: ``"mirrored"``: each hexahedron of the tensor mesh split into six tetrahedra around the body
#: diagonal pointing away from the joint centre (mirrored quadrant by quadrant); ``"overlaid"``:
#: the stiffness averaged over the four splits around the four body diagonals (the "mixed
#: discretisation" of distinct element and finite difference codes, free of the single split's
#: preferred directions, at 1.8 times the matrix non-zeros).
TETRAHEDRA = ("mirrored", "overlaid")
#: Default normal stiffness of the contacts, as k_n d / E' (a stiff joint; see the module tests).
DEFAULT_JOINT_STIFFNESS_RATIO = 100.0
#: Default block width in fracture radii: every far face 8 radii from the fracture centre.
DEFAULT_BLOCK_SIZE_RATIO = 16.0
#: Default geometric growth ratio of the element size away from the fracture region.
DEFAULT_GROWTH_RATIO = 1.3
#: Default growth ratio of the layer thickness above the joint, up to a height equal to the
#: fracture region's half-width (the opening is sensitive to it, the in-plane grading is not).
DEFAULT_JOINT_GROWTH_RATIO = 1.05


@dataclass(frozen=True)
class BlockSettings:
    """The block-and-joint model's geometry, material and contacts (SI units).

    element_size d (m): spacing of the joint nodes over the fracture region; fine_steps (nx, ny):
    the fracture region spans joint nodes -nx..nx by -ny..ny (in steps of d) around the centre;
    block_size (m): full lateral width of the block, whose depth is block_size/2 (the two blocks
    together form a cube); growth_ratio: geometric growth of the element size from the fracture
    region to the far faces (in the plane, and in depth beyond a height equal to the fracture
    region's half-width); joint_growth_ratio: growth of the layer thickness above the joint up
    to that height, from d; youngs_modulus (Pa) and poisson_ratio; joint_stiffness k_n (Pa/m);
    symmetry (see :data:`SYMMETRIES`); tetrahedra (see :data:`TETRAHEDRA`).
    """

    element_size: float
    fine_steps: tuple[int, int]
    block_size: float
    youngs_modulus: float
    poisson_ratio: float
    joint_stiffness: float
    growth_ratio: float = DEFAULT_GROWTH_RATIO
    symmetry: str = "quarter"
    joint_growth_ratio: float = DEFAULT_JOINT_GROWTH_RATIO
    tetrahedra: str = "mirrored"

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "element_size", check_positive("element_size", self.element_size, "m")
        )
        steps = tuple(int(value) for value in np.asarray(self.fine_steps).ravel())
        if len(steps) != 2 or min(steps) < 1:
            raise InputError("fine_steps", self.fine_steps, "must be two integers >= 1")
        object.__setattr__(self, "fine_steps", steps)
        object.__setattr__(self, "block_size", check_positive("block_size", self.block_size, "m"))
        object.__setattr__(
            self, "youngs_modulus", check_positive("youngs_modulus", self.youngs_modulus, "Pa")
        )
        object.__setattr__(self, "poisson_ratio", check_poisson_ratio(self.poisson_ratio))
        object.__setattr__(
            self,
            "joint_stiffness",
            check_positive("joint_stiffness", self.joint_stiffness, "Pa/m"),
        )
        object.__setattr__(
            self,
            "growth_ratio",
            check_in_range("growth_ratio", self.growth_ratio, 1.0, 3.0, low_open=True),
        )
        object.__setattr__(
            self,
            "joint_growth_ratio",
            check_in_range("joint_growth_ratio", self.joint_growth_ratio, 1.0, 3.0),
        )
        if self.tetrahedra not in TETRAHEDRA:
            raise InputError(
                "tetrahedra", self.tetrahedra, f"must be one of {', '.join(TETRAHEDRA)}"
            )
        if self.symmetry not in SYMMETRIES:
            raise InputError("symmetry", self.symmetry, f"must be one of {', '.join(SYMMETRIES)}")
        # The fracture region plus one ring of fine nodes must fit inside the block.
        smallest = 2.0 * ((max(steps) + 2) * self.element_size)
        if self.block_size < smallest:
            raise InputError(
                "block_size",
                self.block_size,
                f"must exceed the fracture region by a margin: >= {smallest:g} m",
            )

    @property
    def plane_strain_modulus(self) -> float:
        """E' = E/(1 - nu^2) (Pa)."""
        return self.youngs_modulus / (1.0 - self.poisson_ratio**2)


@dataclass(frozen=True, eq=False)
class BlockJoint:
    """The block condensed onto its joint: everything the contacts need (built by
    :func:`build_block_joint`).

    node_steps (n_J, 2) int64: joint node (i, j) at (i d, j d) from the centre (i, j >= 0 for the
    quarter model); contact_areas (n_J,) m^2: the modelled block's share of each node's contact
    area (d^2; on a quarter model's symmetry planes d^2/2, at its centre d^2/4);
    tributary_areas (n_J,) m^2: the same share of the P1 tributary area of the joint-face
    triangulation (for reference); condensed_stiffness (n_J, n_J) N/m: S above, symmetric positive
    definite; statistics: mesh and factorisation sizes and timings.
    """

    settings: BlockSettings
    node_steps: np.ndarray
    contact_areas: np.ndarray
    tributary_areas: np.ndarray
    condensed_stiffness: np.ndarray
    statistics: dict[str, Any] = field(default_factory=dict)

    @property
    def n_nodes(self) -> int:
        return int(self.node_steps.shape[0])

    @property
    def positions(self) -> np.ndarray:
        """(n_J, 2) node positions relative to the joint centre (m)."""
        return self.node_steps * self.settings.element_size

    @property
    def multiplicity(self) -> np.ndarray:
        """(n_J,) how many full-plane nodes each modelled node stands for (1, 2 or 4)."""
        if self.settings.symmetry == "none":
            return np.ones(self.n_nodes, dtype=np.int64)
        return np.where(self.node_steps[:, 0] > 0, 2, 1) * np.where(self.node_steps[:, 1] > 0, 2, 1)

    @property
    def spring_stiffness(self) -> np.ndarray:
        """(n_J,) N/m: the spring 2 k_n a_i that an intact contact puts on the block's u_z."""
        return 2.0 * self.settings.joint_stiffness * self.contact_areas

    @property
    def nbytes(self) -> int:
        return int(self.condensed_stiffness.nbytes)


def assemble_elastic_stiffness(mesh, youngs_modulus: float, poisson_ratio: float):
    """P1 linear-elastic stiffness (scipy CSR, N/m) of a ``skfem.MeshTet`` and its basis.

    P1 gradients are constant on a tetrahedron, so one quadrature point integrates the stiffness
    exactly. Dofs are scikit-fem's (``basis.nodal_dofs[c, node]`` for component c).
    """
    from skfem import Basis, ElementTetP1, ElementVector, asm  # optional extra (blocks)
    from skfem.models.elasticity import (  # optional extra (blocks)
        lame_parameters,
        linear_elasticity,
    )

    basis = Basis(mesh, ElementVector(ElementTetP1()), intorder=1)
    stiffness = asm(linear_elasticity(*lame_parameters(youngs_modulus, poisson_ratio)), basis)
    return stiffness.tocsr(), basis


def joint_tributary_areas(mesh) -> np.ndarray:
    """(n_nodes,) P1 tributary area of every node on the joint face z = 0 (0 elsewhere), m^2:
    the integral of its hat function over the face, one third of the adjacent triangles."""
    from skfem import ElementTetP1, FacetBasis, LinearForm, asm  # optional extra (blocks)

    facets = mesh.facets_satisfying(lambda x: x[2] <= 0.0)
    facet_basis = FacetBasis(mesh, ElementTetP1(), facets=facets)

    @LinearForm
    def unit(v, w):
        return v

    return np.asarray(asm(unit, facet_basis))


def condensed_joint_stiffness(
    stiffness, condensed_dofs: np.ndarray, fixed_dofs: np.ndarray, node_order_dofs: np.ndarray
) -> tuple[np.ndarray, dict[str, Any]]:
    """Schur complement of a symmetric positive definite stiffness onto ``condensed_dofs``.

    ``stiffness`` (n, n) sparse; ``fixed_dofs`` are removed (zero displacement);
    ``node_order_dofs`` lists all dofs in the elimination order wanted for the others (a nested
    dissection). The matrix is permuted to [others, condensed] and factorised once by SuperLU
    without pivoting (natural order, symmetric mode); the trailing block of L U is the Schur
    complement K_cc - K_co K_oo^-1 K_oc. Returns it (dense, symmetric) and factorisation
    statistics. Raises :class:`SolverError` if SuperLU pivoted (then the trailing block is not the
    Schur complement) or the factorisation failed.
    """
    n = stiffness.shape[0]
    keep = np.ones(n, dtype=bool)
    keep[np.asarray(fixed_dofs, dtype=np.int64)] = False
    condensed = np.asarray(condensed_dofs, dtype=np.int64)
    if not np.all(keep[condensed]):
        raise InputError("condensed_dofs", "fixed", "must not be fixed dofs")
    is_condensed = np.zeros(n, dtype=bool)
    is_condensed[condensed] = True
    order = np.asarray(node_order_dofs, dtype=np.int64)
    others = order[keep[order] & ~is_condensed[order]]
    permutation = np.concatenate((others, condensed))
    matrix = stiffness[permutation][:, permutation].tocsc()
    start = time.perf_counter()
    try:
        factor = sparse_linalg.splu(
            matrix,
            permc_spec="NATURAL",
            diag_pivot_thresh=0.0,
            options={"SymmetricMode": True},
        )
    except RuntimeError as error:
        raise SolverError(f"sparse factorisation of the block stiffness failed: {error}") from None
    factor_time = time.perf_counter() - start
    size = permutation.size
    identity = np.arange(size)
    if not (np.array_equal(factor.perm_r, identity) and np.array_equal(factor.perm_c, identity)):
        raise SolverError(
            "SuperLU permuted the block stiffness although asked not to: the trailing block of "
            "its factors is not the joint's condensed stiffness"
        )
    first = others.size
    fill = int(factor.nnz)
    lower = factor.L[first:, first:].toarray()
    upper = factor.U[first:, first:].toarray()
    del factor
    schur = lower @ upper
    schur = 0.5 * (schur + schur.T)
    statistics = {
        "free_dofs": int(size),
        "matrix_nonzeros": int(matrix.nnz),
        "factor_nonzeros": fill,
        "factor_megabytes": fill * 12 / 2**20,
        "factor_seconds": factor_time,
    }
    return schur, statistics


def build_block_joint(settings: BlockSettings) -> BlockJoint:
    """Mesh, assemble and condense the block of ``settings`` onto its fracture-region joint nodes.

    The fine region extends one node beyond the fracture region (so that every fracture-region
    node has four fine neighbours); joint nodes outside the fracture region keep their intact
    contact springs inside the factorised stiffness.
    """
    started = time.perf_counter()
    d = settings.element_size
    nx, ny = settings.fine_steps
    half_width = settings.block_size / 2.0
    depth = settings.block_size / 2.0
    ratio = settings.growth_ratio
    x = graded_coordinates(d, nx + 1, half_width, ratio)
    y = graded_coordinates(d, ny + 1, half_width, ratio)
    z = graded_coordinates(
        d,
        1,
        depth,
        ratio,
        near_extent=(max(nx, ny) + 1) * d,
        near_ratio=settings.joint_growth_ratio,
    )
    quarter = settings.symmetry == "quarter"
    mesh = block_tet_mesh(x, y, z, quarter=quarter)
    ix, iy, iz = node_grid_indices(mesh.p, x, y, z)
    stiffness, basis = assemble_elastic_stiffness(
        mesh, settings.youngs_modulus, settings.poisson_ratio
    )
    tributary = joint_tributary_areas(mesh)
    tetrahedra = int(mesh.nelements)
    if settings.tetrahedra == "overlaid":
        # Mixed discretisation: the mean stiffness of the four splits around the four body
        # diagonals, all on the same nodes (renumbered onto the first mesh's).
        lattice = {key: k for k, key in enumerate(zip(ix, iy, iz, strict=True))}
        for diagonal in BODY_DIAGONALS[1:]:
            other = block_tet_mesh(x, y, z, quarter=quarter, diagonal=diagonal)
            jx, jy, jz = node_grid_indices(other.p, x, y, z)
            renumber = np.fromiter(
                (lattice[key] for key in zip(jx, jy, jz, strict=True)), np.int64, jx.size
            )
            overlay = replace(mesh, t=renumber[other.t])
            overlay_stiffness, _ = assemble_elastic_stiffness(
                overlay, settings.youngs_modulus, settings.poisson_ratio
            )
            stiffness = stiffness + overlay_stiffness
            tributary = tributary + joint_tributary_areas(overlay)
            tetrahedra += int(other.nelements)
        stiffness = (stiffness / len(BODY_DIAGONALS)).tocsr()
        tributary = tributary / len(BODY_DIAGONALS)
    assembled = time.perf_counter()
    dofs = basis.nodal_dofs  # (3, n_nodes)
    on_joint = iz == 0
    in_region = on_joint & (np.abs(ix) <= nx) & (np.abs(iy) <= ny)
    # Contact springs of the joint nodes outside the fracture region stay in the sparse matrix.
    outside = np.flatnonzero(on_joint & ~in_region)
    area_outside = tributary[outside]
    springs = np.zeros(stiffness.shape[0])
    springs[dofs[2, outside]] = 2.0 * settings.joint_stiffness * area_outside
    stiffness = (stiffness + sparse.diags(springs)).tocsr()
    far = (np.abs(ix) == x.size - 1) | (np.abs(iy) == y.size - 1) | (iz == z.size - 1)
    fixed = [dofs[:, far].ravel()]
    if quarter:
        fixed += [dofs[0, ix == 0], dofs[1, iy == 0]]
    fixed_dofs = np.unique(np.concatenate(fixed))
    region = np.flatnonzero(in_region)
    # Joint nodes in a fixed order: by (i, j) (mesh node numbering is scikit-fem's).
    region = region[np.lexsort((iy[region], ix[region]))]
    node_order = nested_dissection_order(ix, iy, iz)
    dof_order = dofs[:, node_order].T.ravel()
    schur, statistics = condensed_joint_stiffness(stiffness, dofs[2, region], fixed_dofs, dof_order)
    node_steps = np.stack([ix[region], iy[region]], axis=1).astype(np.int64)
    share = np.ones(region.size)
    if quarter:
        on_x, on_y = node_steps[:, 0] == 0, node_steps[:, 1] == 0
        share = np.where(on_x, 0.5, 1.0) * np.where(on_y, 0.5, 1.0)
    statistics.update(
        {
            "symmetry": settings.symmetry,
            "nodes": int(mesh.nvertices),
            "tetrahedra": tetrahedra,
            "lattice": (int(x.size), int(y.size), int(z.size)),
            "block_half_width": float(half_width),
            "block_depth": float(depth),
            "joint_nodes": int(region.size),
            "assembly_seconds": assembled - started,
            "total_seconds": time.perf_counter() - started,
        }
    )
    return BlockJoint(
        settings=settings,
        node_steps=node_steps,
        contact_areas=share * d * d,
        tributary_areas=tributary[region],
        condensed_stiffness=schur,
        statistics=statistics,
    )


def intact_flexibility(joint: BlockJoint) -> np.ndarray:
    """H = (S + D)^-1 (m/N), dense, by Cholesky."""
    matrix = joint.condensed_stiffness + np.diag(joint.spring_stiffness)
    try:
        factor = scipy.linalg.cho_factor(matrix, lower=False, check_finite=False)
    except np.linalg.LinAlgError as error:
        raise SolverError(f"the intact-joint stiffness is not positive definite: {error}") from None
    return scipy.linalg.cho_solve(factor, np.eye(matrix.shape[0]), check_finite=False)


@dataclass(frozen=True, eq=False)
class PennyOpenings:
    """Openings of a uniformly pressurised disc of broken contacts (full-plane quantities).

    positions (n, 2) m of the modelled joint nodes (quarter model: x, y >= 0); broken (n,) bool;
    openings (n,) m (joint opening w = 2 u_z; at intact nodes the small contact opening);
    equivalent_radius R_eq = (broken area/pi)^(1/2) m; volume m^3 (full plane); net_pressure Pa.
    """

    positions: np.ndarray
    broken: np.ndarray
    openings: np.ndarray
    equivalent_radius: float
    volume: float
    net_pressure: float

    @property
    def center_opening(self) -> float:
        at_center = np.flatnonzero(np.all(np.abs(self.positions) < 1e-9, axis=1))
        return float(self.openings[at_center[0]])


def pressurised_penny_openings(
    joint: BlockJoint, radius: float, net_pressure: float = 1.0
) -> PennyOpenings:
    """Static check: break the contacts within ``radius`` (node distance, 1e-9 relative slack)
    of the centre, load them with ``net_pressure`` and solve (S + D_intact) u = p a_B directly
    (dense Cholesky; independent of the Woodbury path of :class:`BlockResponse`).

    Compare with Sneddon (docs/physics.md section 3) at the returned equivalent radius.
    """
    radius = check_positive("radius", radius, "m")
    pressure = check_positive("net_pressure", net_pressure, "Pa")
    positions = joint.positions
    broken = np.hypot(positions[:, 0], positions[:, 1]) <= radius * (1.0 + 1e-9)
    steps = joint.settings.fine_steps
    if np.any(
        broken
        & (
            (np.abs(joint.node_steps[:, 0]) >= steps[0])
            | (np.abs(joint.node_steps[:, 1]) >= steps[1])
        )
    ):
        raise InputError("radius", radius, "must leave the disc inside the fracture region")
    springs = np.where(broken, 0.0, joint.spring_stiffness)
    matrix = joint.condensed_stiffness + np.diag(springs)
    loads = np.where(broken, pressure * joint.contact_areas, 0.0)
    try:
        factor = scipy.linalg.cho_factor(matrix, check_finite=False)
    except np.linalg.LinAlgError as error:
        raise SolverError(f"the joint stiffness is not positive definite: {error}") from None
    displacement = scipy.linalg.cho_solve(factor, loads, check_finite=False)
    openings = 2.0 * displacement
    factor_full = 4.0 if joint.settings.symmetry == "quarter" else 1.0
    area = factor_full * float(joint.contact_areas[broken].sum())
    volume = factor_full * float(joint.contact_areas[broken] @ openings[broken])
    return PennyOpenings(
        positions=positions,
        broken=broken,
        openings=openings,
        equivalent_radius=math.sqrt(area / math.pi),
        volume=volume,
        net_pressure=pressure,
    )


@lru_cache(maxsize=2)
def cached_block_joint(settings: BlockSettings) -> BlockJoint:
    """:func:`build_block_joint` memoised on the (frozen, hashable) settings, in this process.

    The condensed joint depends on the settings alone and is never modified by a response, so
    runs on the same block in one process (a sweep worker running several strength rules, or
    calibration and verification runs of the block model) pay for its factorisation once. At
    most two joints are kept (their dense condensed stiffness: n_J^2 doubles, 4 MB for the
    quarter model at R = 22 d).
    """
    return build_block_joint(settings)
