"""Build a fracture-plane mesh from a plain specification (what the CLI's ``--mesh`` flags give).

A :class:`MeshSpec` names a mesh family (``square``, ``rotated``, ``perturbed``, ``triangles``,
``polygons``) or a file, with the element size and the domain; :func:`build_mesh` dispatches
through a registry of builders, one per family.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from toughcal.mesh import builders, unstructured  # noqa: F401  (they register their families)
from toughcal.mesh.core import Mesh
from toughcal.mesh.files import read_csv_mesh
from toughcal.mesh.io import read_mesh
from toughcal.mesh.registry import MESH_FAMILIES
from toughcal.validation import InputError, check_in_range, check_integer, check_positive

__all__ = ["MeshSpec", "MESH_FAMILIES", "build_mesh"]


@dataclass(frozen=True)
class MeshSpec:
    """A mesh family or file and its size.

    kind: ``square`` | ``rotated`` | ``perturbed`` | ``triangles`` | ``polygons`` | a file path;
    element_size d (m) and domain_size (full width, m) for the generated families; rotation
    (degrees, ``rotated``), perturbation (fraction of d, ``perturbed``), seed (random families).
    """

    kind: str = "square"
    element_size: float | None = None
    domain_size: float | None = None
    rotation: float = 0.0
    perturbation: float = 0.25
    seed: int = 0

    @property
    def is_file(self) -> bool:
        return self.kind not in MESH_FAMILIES

    def __post_init__(self) -> None:
        if not isinstance(self.kind, str):
            raise InputError(
                "mesh", self.kind, f"must be one of {', '.join(MESH_FAMILIES)} or a file path"
            )
        check_integer("seed", self.seed, 0)
        if not self.is_file:
            if self.element_size is not None:
                check_positive("element_size", self.element_size, "m")
            if self.domain_size is not None:
                check_positive("domain_size", self.domain_size, "m")
            check_in_range("rotation", self.rotation, -360.0, 360.0)
            check_in_range("perturbation", self.perturbation, 0.0, 0.3)
        elif not Path(self.kind).is_file():
            raise InputError(
                "mesh", self.kind, f"must be one of {', '.join(MESH_FAMILIES)} or an existing file"
            )


def build_mesh(spec: MeshSpec, center: tuple[float, float] = (0.0, 0.0)) -> Mesh:
    """The mesh a specification describes, with the injection point ``center`` at a cell centre
    (generated families) or anywhere inside it (files)."""
    if spec.is_file:
        if Path(spec.kind).suffix.lower() == ".csv":  # the element-table layout of the export
            return read_csv_mesh(spec.kind)[0]
        return read_mesh(spec.kind)
    if spec.element_size is None or spec.domain_size is None:
        raise InputError(
            "element_size", spec.element_size, "and domain_size are needed to build a mesh"
        )
    if spec.domain_size < 7.0 * spec.element_size:
        raise InputError(
            "domain_size",
            spec.domain_size,
            f"must be at least 7 element sizes ({7 * spec.element_size:g} m) (initial disc)",
        )
    return MESH_FAMILIES[spec.kind](spec, center)
