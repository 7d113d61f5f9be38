"""Exports for a user's own model: read a fracture-plane mesh, write per-element strengths.

- :mod:`.fracture_mesh`: :func:`read_fracture_mesh` (any meshio format, or a CSV of elements);
- :mod:`.outputs`: :func:`write_strength_outputs` (CSV, VTU for ParaView, a 3DEC script; all or
  nothing);
- :mod:`.mesh_strengths`: the ``toughcal strength --mesh FILE`` mode that joins them.
"""

from toughcal.export.outputs import write_strength_outputs
from toughcal.mesh.files import read_csv_mesh, read_fracture_mesh

__all__ = ["read_fracture_mesh", "read_csv_mesh", "write_strength_outputs"]
