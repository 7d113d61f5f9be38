"""The registry of generated mesh families: name -> builder ``(spec, center) -> Mesh``.

A family registers itself where it is implemented (as meshio registers formats):

>>> from toughcal.mesh.registry import register_mesh_family
>>> def _hexagons(spec, center):
...     return hexagon_mesh(spec.element_size, spec.domain_size, center, seed=spec.seed)
>>> register_mesh_family("hexagons", _hexagons)

and :mod:`toughcal.mesh.factory` imports the module. ``spec`` is a
:class:`~toughcal.mesh.factory.MeshSpec` (element_size, domain_size, rotation, perturbation,
seed); the CLI's ``--mesh`` choices and the study's families are read from
:data:`MESH_FAMILIES`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from toughcal.validation import register

__all__ = ["MESH_FAMILIES", "register_mesh_family"]

#: Generated mesh families and their builders, in registration order.
MESH_FAMILIES: dict[str, Callable[[Any, tuple[float, float]], Any]] = {}


def register_mesh_family(name: str, builder: Callable[[Any, tuple[float, float]], Any]) -> None:
    """Make ``builder`` the mesh family ``name`` (``--mesh name``)."""
    register(MESH_FAMILIES, name, builder, "builder(spec, center)", reserved=("imported",))
